"""Figures of one scenario's terrain: Fig. 5 (adhesion and perturbation maps) and Fig. 7 (3-D pit)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mudpit.experiments.store.files import save_figure
from mudpit.terrain.adhesion import AdhesionConfig, GridSpec, rasterise_perturbation
from mudpit.terrain.pit import height_at_points
from mudpit.terrain.scenarios import Scenario


def _pit_raster(scenario: Scenario, config: AdhesionConfig, margin_m: float = 1.0):
    grid = GridSpec.covering(scenario.a_m + margin_m, scenario.b_m + margin_m, config.cell_m)
    x, y = grid.cell_centres()
    xx, yy = np.meshgrid(x, y)
    z = height_at_points(scenario.pit, np.stack([xx, yy], axis=-1))
    dmu = rasterise_perturbation(scenario.pit, scenario.noise_seed, grid, config)
    return xx, yy, z, dmu


def adhesion_maps(scenario: Scenario, out_path: Path, config: AdhesionConfig = AdhesionConfig()) -> Path:
    """Fig. 5: (a) the pit coloured by adhesion mu(x, y), (b) the perturbation Delta mu in [-A, A]."""
    xx, yy, z, dmu = _pit_raster(scenario, config)
    amp = config.amplitude
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    mu = scenario.mu_base + dmu
    colours = plt.cm.viridis((mu - (scenario.mu_base - amp)) / (2 * amp))
    ax.plot_surface(xx, yy, z, facecolors=colours, rstride=2, cstride=2, linewidth=0, antialiased=False)
    mappable = plt.cm.ScalarMappable(cmap="viridis")
    mappable.set_clim(scenario.mu_base - amp, scenario.mu_base + amp)
    fig.colorbar(mappable, ax=ax, shrink=0.6, pad=0.15, label="adhesion coefficient mu")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"(a) {scenario.id}")
    ax2 = fig.add_subplot(1, 2, 2)
    im = ax2.pcolormesh(xx, yy, dmu, cmap="RdBu_r", vmin=-amp, vmax=amp, shading="auto")
    t = np.linspace(0, 2 * np.pi, 200)
    ax2.plot(scenario.a_m * np.cos(t), scenario.b_m * np.sin(t), "k--", lw=1, label="rim")
    ax2.set_aspect("equal")
    ax2.set(xlabel="x (m)", ylabel="y (m)", title=f"(b) perturbation, noise seed {scenario.noise_seed}")
    ax2.legend(loc="upper right")
    fig.colorbar(im, ax=ax2, label="Delta mu")
    path = save_figure(fig, out_path)
    plt.close(fig)
    return path


def pit_surface(scenario: Scenario, out_path: Path, config: AdhesionConfig = AdhesionConfig()) -> Path:
    """Fig. 7: the 3-D pit with the short semi-axis b_m and the depth d marked."""
    xx, yy, z, _ = _pit_raster(scenario, config, margin_m=1.5)
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(xx, yy, z, cmap="copper", rstride=3, cstride=3, linewidth=0, alpha=0.85)
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(scenario.a_m * np.cos(t), scenario.b_m * np.sin(t), 0 * t, "k", lw=1.5)
    ax.plot([0, 0], [0, scenario.b_m], [0, 0], "r", lw=2.5)
    ax.text(0, scenario.b_m / 2, 0.05, f"b_m = {scenario.b_m:.2f} m", color="r")
    ax.plot([0, 0], [0, 0], [-scenario.depth, 0], "b", lw=2.5)
    ax.text(0.1, 0, -scenario.depth / 2, f"d = {scenario.depth:.2f} m", color="b")
    ax.plot([0, scenario.a_m], [0, 0], [0, 0], "g", lw=2.5)
    ax.text(scenario.a_m / 2, 0, 0.05, f"a_m = {scenario.a_m:.2f} m", color="g")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"Parametric mud pit {scenario.id}")
    ax.set_box_aspect((np.ptp(xx), np.ptp(yy), max(3 * scenario.depth, 1.0)))
    path = save_figure(fig, out_path)
    plt.close(fig)
    return path
