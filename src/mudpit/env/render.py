"""Top view of the roller in the pit, drawn with matplotlib (Gymnasium's ``render_mode="rgb_array"``).

The pit is drawn as height contours inside its rim ellipse (Eq. 1), the machine from the simulator's
pose: the drum as a 1.60 m x 2.13 m rectangle, the front frame from the drum to the articulation joint,
the rear frame from the joint to the rear axle, both rear tyres (1.50 m x 0.595 m), and the path the
drum centre has driven in this episode. Figures are built with the object-oriented API on an Agg canvas
(no pyplot state), so rendering is safe in any process.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, Polygon

from mudpit.tables import DRUM, REAR_WHEEL


def _rectangle(centre_xy, forward_xy, length, width):
    """Corners of a rectangle of ``length`` along the unit vector ``forward_xy`` and ``width`` across."""
    f = np.asarray(forward_xy, float)
    f = f / max(np.linalg.norm(f), 1e-9)
    left = np.array([-f[1], f[0]])
    c = np.asarray(centre_xy, float)
    hl, hw = 0.5 * length * f, 0.5 * width * left
    return np.array([c + hl + hw, c + hl - hw, c - hl - hw, c - hl + hw])


def draw_scene(ax, a_m: float, b_m: float, depth_m: float, points, path_xy=None, title: str | None = None):
    """Draw pit, path and machine into ``ax``. ``points``: a :class:`MachinePoints` of NumPy arrays."""
    reach = max(a_m, b_m) + 4.0  # the whole machine stays in view until it is well out of the pit
    u = np.linspace(-reach, reach, 161)
    x, y = np.meshgrid(u, u)
    rho2 = (x / a_m) ** 2 + (y / b_m) ** 2
    z = np.where(rho2 < 1.0, depth_m * (rho2 - 1.0), np.nan)  # Eq. (1), inside the rim only
    ax.set_facecolor("#d8cdb4")  # the level ground around the pit
    ax.contourf(x, y, z, levels=np.linspace(-depth_m, 0.0, 9), cmap="copper", alpha=0.9)
    ax.add_patch(Ellipse((0.0, 0.0), 2 * a_m, 2 * b_m, fill=False, ec="k", lw=1.2, ls="--"))
    if path_xy is not None and len(path_xy) > 1:
        p = np.asarray(path_xy)
        ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.5)

    front_x = points.front_axes[:2, 0]
    rear_x = points.rear_axes[:2, 0]
    drum, joint, wheels = points.drum[:2], points.joint[:2], points.rear_wheels[:, :2]
    axle = wheels.mean(axis=0)
    ax.plot([drum[0], joint[0]], [drum[1], joint[1]], color="tab:orange", lw=5, solid_capstyle="round")
    ax.plot([joint[0], axle[0]], [joint[1], axle[1]], color="tab:orange", lw=7, solid_capstyle="round")
    ax.plot([wheels[0, 0], wheels[1, 0]], [wheels[0, 1], wheels[1, 1]], color="0.3", lw=2)
    ax.add_patch(Polygon(_rectangle(drum, front_x, DRUM.diameter_m, DRUM.width_m), fc="0.55", ec="k"))
    for w in wheels:
        ax.add_patch(Polygon(_rectangle(w, rear_x, REAR_WHEEL.diameter_m, REAR_WHEEL.width_m), fc="0.15"))
    ax.plot(*joint, "o", color="k", ms=4)
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize=9)


def render_rgb(a_m, b_m, depth_m, points, path_xy=None, title=None, size_px: int = 480) -> np.ndarray:
    """The scene as an (size_px, size_px, 3) uint8 RGB array."""
    dpi = 96
    fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.12, 0.1, 0.85, 0.82))
    draw_scene(ax, a_m, b_m, depth_m, points, path_xy, title)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
