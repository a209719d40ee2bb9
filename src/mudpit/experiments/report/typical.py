"""The typical pits of Section 4.5.1 (Figs. 21-32): one episode of every representative run on each."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from mudpit.agents import registry
from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.env.functional import ZONES
from mudpit.experiments.evaluation.evaluate import env_params_for, episode_metrics
from mudpit.experiments.evaluation.rollout import episode_files, read_trajectory, run_episodes
from mudpit.experiments.evaluation.statistics import finite_or_none
from mudpit.experiments.report.cache import reference_key, run_key
from mudpit.experiments.report.document import Document, new_figure
from mudpit.experiments.report.runs import label_of
from mudpit.experiments.report.sections import bar_groups
from mudpit.experiments.store.files import atomic_write_text
from mudpit.experiments.viewer.page import REPLAY_META, write_html
from mudpit.tables import PAPER_TYPICAL
from mudpit.terrain.pit import height_at_points
from mudpit.terrain.scenarios import TYPICAL_SCENARIOS
from mudpit.text import number

# ---- 5. the typical pits -----------------------------------------------------------------------------------

#: The paper's figure numbers of the typical pits: 3-D path, climb height, adhesion, dwell (Figs. 21-32).
TYPICAL_FIGURES = {"easy": 21, "medium": 25, "hard": 29}


def typical_path(out_dir, name: str) -> Path:
    """Where a report in ``out_dir`` keeps the figures of run (or ``heuristic``) ``name`` on the typical
    pits, ``{"metrics": {pit: figures}}``; their trajectories lie beside it as ``<name>.<pit>.npz``."""
    return Path(out_dir) / "typical" / f"{name}.json"


def typical_episodes(name: str, load, pits_params, key_fields: dict, say) -> dict:
    """{pit: (arrays of :func:`trajectory_arrays`, figures of :func:`evaluate.episode_metrics`)} of the
    policy ``load(env_params) -> (policy, params)`` on the three typical pits (``pits_params()``: their
    test MDP, in the order of ``TYPICAL_SCENARIOS``), cached as trajectory files (``mudpit view`` replays
    them) and a JSON of the figures under ``OUT/typical``."""
    pits = list(TYPICAL_SCENARIOS)
    summary_path = typical_path(say.out_dir, name)
    folder = summary_path.parent
    # the trajectories carry what the replay page reads (an older report's lack the outcome)
    key = {
        **key_fields,
        "scenarios": [TYPICAL_SCENARIOS[p] for p in pits],
        "trajectory_meta": sorted(REPLAY_META),
    }
    try:
        stored = json.loads(summary_path.read_text())
        if stored.get("cache_key") == key:
            out = {p: (read_trajectory(folder / f"{name}.{p}.npz")[0], stored["metrics"][p]) for p in pits}
            say.reused.append(summary_path.name)
            return out
    except (OSError, ValueError, KeyError, AttributeError):  # absent, corrupt or stale: run them again
        pass
    env_params = pits_params()
    dt = env_params.config.dt
    policy, params = load(env_params)
    traj = jax.tree.map(
        np.asarray, run_episodes(env_params, policy, params, jax.random.PRNGKey(0), [0, 1, 2])
    )
    figures = jax.tree.map(np.asarray, episode_metrics(traj, env_params.bank.depth, dt))
    out, metrics = {}, {}
    for i, p in enumerate(pits):
        metrics[p] = {
            "success": bool(figures["success"][i]),
            "escape_time_s": finite_or_none(figures["escape_time_s"][i]),
            "peak_climb_m": finite_or_none(figures["peak_climb_m"][i]),
            "mean_adhesion": finite_or_none(figures["mean_adhesion"][i]),
            "dwell": {z: finite_or_none(figures["dwell"][i, k]) for k, z in enumerate(ZONES)},
        }
    paths = episode_files(env_params, traj, [folder / f"{name}.{p}.npz" for p in pits], {"policy": name})
    for p, path in zip(pits, paths, strict=True):
        out[p] = (read_trajectory(path)[0], metrics[p])
    atomic_write_text(summary_path, json.dumps({"cache_key": key, "metrics": metrics}))
    say.evaluated.append(summary_path.name)
    return out


def typical_section(doc: Document, chosen, config, say):
    from mudpit.terrain.scenarios import get_scenario

    doc.heading("The typical pits of Section 4.5.1 (Figs. 21-32)")
    doc.text(
        "Each algorithm's seed-0 mean-action policy (the first seed where a run has no seed 0) and the "
        "recovery heuristic, one episode per pit. Dwell: the fraction of the episode's steps the drum "
        "centre spent in each adhesion zone (relative to the pit's mu_base, docs/design.md §6)."
    )
    built = []  # the pits' test MDP, settled once for every policy and only when one is not cached

    def pits_params():
        if not built:
            built.append(env_params_for([get_scenario(sid) for sid in TYPICAL_SCENARIOS.values()], config))
        return built[0]

    episodes, names = {}, []
    for key in [(a, "full") for a in registry.PAPER_ALGORITHMS]:
        if key in chosen:
            run = chosen[key]
            key_fields = run_key(run, [], 0)
            episodes[label_of(key)] = typical_episodes(
                run.name, run.seed0_policy, pits_params, key_fields, say
            )
            names.append(run.name)
    heuristic = lambda _: (RecoveryHeuristic(), ())  # noqa: E731
    key_fields = reference_key(config, [], 0)
    episodes["heuristic"] = typical_episodes("heuristic", heuristic, pits_params, key_fields, say)
    names.append("heuristic")
    folder = typical_path(say.out_dir, "heuristic").parent
    for pit, sid in TYPICAL_SCENARIOS.items():
        scenario = get_scenario(sid)
        first_figure = TYPICAL_FIGURES[pit]
        doc.heading(f"{pit}: mu_base {scenario.mu_base}, d {scenario.depth} m, b_m {scenario.b_m} m", 3)
        trajectories = [f"{name}.{pit}.npz" for name in names]
        replay = write_html([folder / t for t in trajectories], folder / f"{pit}.html")
        doc.link(
            f"3-D replay of every policy above on the {pit} pit (typical/{replay.name}; the same page as "
            f"`mudpit view {' '.join(trajectories)} --out {replay.name}` in typical/)",
            f"typical/{replay.name}",
        )
        _typical_figures(doc, pit, first_figure, scenario, {lbl: ep[pit] for lbl, ep in episodes.items()})
        rows = []
        for label, ep in episodes.items():
            m = ep[pit][1]
            paper = PAPER_TYPICAL.get((pit, label))
            rows.append(
                [
                    label,
                    "yes" if m["success"] else "no",
                    number(m["escape_time_s"]),
                    number(m["peak_climb_m"], ".3f"),
                    number(m["mean_adhesion"], ".4f"),
                    *(number(100 * m["dwell"][z], ".1f") for z in ZONES),
                    ("yes" if paper.escaped else "no") if paper else "-",
                    number(paper.escape_time_s) if paper else "-",
                    number(paper.peak_climb_m, ".3f") if paper else "-",
                ]
            )
        header = [
            "algorithm",
            "escaped",
            "escape time s",
            "peak climb m",
            "mean adhesion",
            *(f"dwell {z} %" for z in ZONES),
            "paper escaped",
            "paper time s",
            "paper peak climb m",
        ]
        doc.table(header, rows)


def _time_series(
    doc: Document, runs: dict, key: str, reference, ylabel: str, name: str, caption: str, **style
):
    """One trajectory quantity against time for every run over one pit, with a horizontal reference
    line ``(value, linestyle, label)``."""
    fig = new_figure()
    ax = fig.add_subplot()
    for label, (arrays, _) in runs.items():
        ax.plot(arrays["time_s"], arrays[key], label=label, **style)
    value, linestyle, reference_label = reference
    ax.axhline(value, color="k", ls=linestyle, lw=1, label=reference_label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    doc.figure(fig, name, caption)


def _typical_figures(doc: Document, pit: str, number: int, scenario, runs: dict):

    fig = new_figure((6.4, 5.0))
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    reach = max(scenario.a_m, scenario.b_m) * 1.3
    u = np.linspace(-reach, reach, 61)
    x, y = np.meshgrid(u, u)
    ax.plot_surface(
        x,
        y,
        height_at_points(scenario.pit, np.stack([x, y], -1)),
        cmap="copper",
        alpha=0.4,
        linewidth=0,
        zorder=1,
    )
    for label, (arrays, _) in runs.items():
        xyz = np.vstack([arrays["start_pos"][None], arrays["drum_pos"]])
        ground = height_at_points(scenario.pit, xyz[:, :2])
        ax.plot(xyz[:, 0], xyz[:, 1], ground, lw=1.5, label=label, zorder=3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7, loc="upper left")
    doc.figure(fig, f"fig{number}_{pit}_path3d", f"Drum paths over the {pit} pit (Fig. {number}).")

    _time_series(
        doc, runs, "climb_height", (scenario.depth, "--", f"rim, d = {scenario.depth:.2f} m"),
        "climb height d - h_sink (m)", f"fig{number + 1}_{pit}_climb",
        f"Climb height against time, {pit} pit (Fig. {number + 1}).",
    )  # fmt: skip
    _time_series(
        doc, runs, "mu_point", (scenario.mu_base, ":", f"mu_base = {scenario.mu_base:.2f}"),
        "adhesion under the drum", f"fig{number + 2}_{pit}_adhesion",
        f"Adhesion met along the path, {pit} pit (Fig. {number + 2}).", lw=1,
    )  # fmt: skip

    fig = new_figure()
    ax = fig.add_subplot()
    dwell = {
        label: ([100 * (m["dwell"][z] or 0.0) for z in ZONES], [0.0] * len(ZONES))
        for label, (_, m) in runs.items()
    }
    bar_groups(ax, [f"{z} adhesion" for z in ZONES], dwell, "time in zone (%)")
    doc.figure(
        fig, f"fig{number + 3}_{pit}_dwell", f"Dwell time per adhesion zone, {pit} pit (Fig. {number + 3})."
    )
