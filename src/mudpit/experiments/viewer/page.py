"""Replays of recorded episodes: one self-contained 3-D HTML page, and videos of the same scene.

``mudpit view TRAJ.npz [TRAJ2.npz ...] --out FILE.html`` writes a page that opens offline (no server,
every asset inlined): the pit surface coloured by the adhesion field the vehicle met, the rim and the
axes, each recorded roller as two rigid bodies posed per step (drum, front frame, rear frame with cab,
rear wheels; the articulation shows as the angle between them), the drum's path traced under it, a
legend that toggles each trajectory, play/pause, a time slider, and beside the scene climb height,
mu_eff and drum slip against time with a cursor on the slider's step. The mouse rotates, zooms and pans.

Drawing library: three.js (MIT), vendored from its npm package (``assets/``, version in
``THREE_VERSION``). Its minified core and WebGL module are 0.75 MB (1.0 MB as the page's base64 data
URLs), so the page for one 256-step trajectory is about 1.6 MB and four are about 2.0 MB. A step only
re-poses two rigid groups per roller (one matrix per body) and extends the path's draw range; with the
charts and the table that is about 2 ms for four trajectories in headless Chromium on this project's
CPU, far inside a 60 Hz frame, and the drawing itself is one static scene for the GPU. plotly.js, the
other candidate, is 4.8 MB minified by itself (plotly 7.2's bundle), nearly the whole 5 MB budget of a
page before any data, and its 3-D traces have no rigid transforms: every pose would be new mesh data.

``--video FILE.mp4|.gif`` renders the page itself in headless Chromium (driven by Selenium, with the
system's ``chromedriver``) from a chosen camera and encodes the frames with imageio (ffmpeg from
imageio-ffmpeg for MP4, Pillow for GIF), so a video shows exactly the scene of the page.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import math
import numbers
import shutil
import tempfile
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import contourpy
import jax.numpy as jnp
import numpy as np
from matplotlib import colormaps

from mudpit.experiments.evaluation.rollout import read_trajectory
from mudpit.experiments.store.files import atomic_write_bytes, atomic_write_text
from mudpit.options import CAMERAS
from mudpit.tables import DRUM, REAR_WHEEL
from mudpit.terrain.adhesion import adhesion_at
from mudpit.terrain.pit import height_at_points
from mudpit.terrain.scenarios import build_bank, get_scenario
from mudpit.vehicle.params import VehicleParams

THREE_VERSION = "0.185.1"
# tab10: distinct on the viridis-coloured pit and for the common colour-vision deficiencies
RUN_COLOURS = ("#1f77b4", "#ff7f0e", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")
VIRIDIS_STOPS = 9  # colour-map stops sent to the page; it interpolates between them per vertex
TERRAIN_CELLS = 120  # per side of the drawn surface: 0.1-0.25 m cells, far finer than the 1.6 m drum
GROUND_MARGIN_M = 4.0  # level ground drawn around the rim: the whole machine stays on it
CONTOUR_RINGS = 5  # height contours at every fifth of the depth
# what a replay reads from a trajectory's metadata besides the pit (checked in terrain_data), and its type
REPLAY_META = {"scenario": str, "dt_s": numbers.Real, "policy": str, "outcome": str}
VIDEO_KINDS = (".mp4", ".gif")
DECIMALS = 3  # mm and mrad: below anything the eye sees, keeps the page small


@dataclass(frozen=True)
class Replay:
    """One recorded trajectory as the viewer reads it."""

    path: Path
    arrays: dict[str, np.ndarray]
    meta: dict


def load_replays(paths) -> list[Replay]:
    """Read trajectory files (refusing unreadable or other-version ones) that all share one pit."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("give at least one trajectory file")
    replays = [Replay(p, *read_trajectory(p)) for p in paths]
    for r in replays:
        missing = [k for k in REPLAY_META if k not in r.meta]
        if missing:
            raise ValueError(f"{r.path}: its metadata lacks {missing}")
        mistyped = [k for k, kind in REPLAY_META.items() if not _is_a(r.meta[k], kind)]
        if mistyped:
            raise ValueError(f"{r.path}: its metadata {mistyped} are of the wrong type; record it again")
        if not (math.isfinite(r.meta["dt_s"]) and r.meta["dt_s"] > 0):
            raise ValueError(f"{r.path}: its control step dt_s = {r.meta['dt_s']} is not a positive time")
    for key in ("scenario", "dt_s"):
        if len({r.meta[key] for r in replays}) != 1:
            listed = ", ".join(f"{r.path.name}: {r.meta[key]}" for r in replays)
            raise ValueError(f"the trajectories differ in {key} ({listed}); view each pit on its own")
    return replays


def _is_a(value, kind) -> bool:
    """``isinstance``, but JSON's true and false are no numbers."""
    return isinstance(value, kind) and not isinstance(value, bool)


# ---- the scene ---------------------------------------------------------------------------------------


def _rounded(a) -> list:
    return np.round(np.asarray(a, dtype=np.float64), DECIMALS).tolist()


def terrain_data(scenario_id: str, meta: dict) -> dict:
    """Surface heights (Eq. 1) and the adhesion field on a grid, for the pit of ``scenario_id``.

    The recorded pit geometry must match this mudpit's scenario of that id (refused otherwise), so the
    drawn pit is the one the episode was driven on."""
    scenario = get_scenario(scenario_id)
    here = {
        "depth_m": scenario.depth,
        "a_m": scenario.a_m,
        "b_m": scenario.b_m,
        "mu_base": scenario.mu_base,
        "noise_seed": scenario.noise_seed,
    }
    for key, value in here.items():
        if key not in meta:
            raise ValueError(f"the trajectory's metadata lacks {key!r}, which its pit needs")
        if not _is_a(meta[key], numbers.Real):
            raise ValueError(f"the trajectory's metadata has {key} = {meta[key]!r}, not a number")
        if not np.isclose(meta[key], value, rtol=1e-6):
            raise ValueError(
                f"scenario {scenario_id} has {key} = {value} here but the trajectory was recorded "
                f"with {meta[key]}; record it again with this mudpit"
            )
    bank = build_bank([scenario])
    reach = max(scenario.a_m, scenario.b_m) + GROUND_MARGIN_M
    u = np.linspace(-reach, reach, TERRAIN_CELLS + 1)
    xy = jnp.asarray(np.stack(np.meshgrid(u, u), axis=-1), jnp.float32)  # [row = y, column = x]
    z = height_at_points(scenario.pit, xy)
    mu = np.asarray(adhesion_at(bank.field(0), xy))
    # height contours: the bowl of a shallow pit hardly shades, its rings show the depth
    contours = contourpy.contour_generator(u, u, z, line_type="Separate")
    levels = -scenario.depth * np.arange(1, CONTOUR_RINGS) / CONTOUR_RINGS
    rings = [
        {"z": round(float(level), DECIMALS), "xy": _rounded(line.ravel())}
        for level in levels
        for line in contours.lines(level)
    ]
    stops = colormaps["viridis"](np.linspace(0.0, 1.0, VIRIDIS_STOPS))[:, :3]
    return {
        "id": scenario.id,
        "a_m": scenario.a_m,
        "b_m": scenario.b_m,
        "depth_m": scenario.depth,
        "mu_base": scenario.mu_base,
        "reach_m": reach,
        "cells": TERRAIN_CELLS,
        "z": _rounded(z.ravel()),
        "contours": rings,
        "mu": np.round(mu.ravel(), 4).tolist(),
        "mu_range": [float(mu.min()), float(mu.max())],
        "colormap": np.round(stops, 4).tolist(),
    }


def vehicle_drawing(vehicle: VehicleParams = VehicleParams()) -> dict:
    """The roller's parts in the joint frame (x forward, y left, z up, origin on the ground under the
    joint). Drum and wheels are the simulated ones (Tables 1 and 3); the frames and the cab are drawn
    only, at the size of a 20 t single-drum roller, and play no part in the physics."""
    half_drum = 0.5 * DRUM.width_m
    drum_x = float(vehicle.drum_centre[0])
    rear_x = float(vehicle.rear_wheel_centres[0, 0])
    boxes = [
        # front frame: drawbar from the joint to the drum, and the yoke's side plates around the drum
        {"body": "front", "min": [0.0, -0.45, 0.55], "max": [drum_x - DRUM.radius_m, 0.45, 1.05]},
        {"body": "front", "min": [0.45, half_drum + 0.03, 0.45], "max": [2.55, half_drum + 0.13, 1.2]},
        {"body": "front", "min": [0.45, -half_drum - 0.13, 0.45], "max": [2.55, -half_drum - 0.03, 1.2]},
        {"body": "front", "min": [0.45, -half_drum - 0.13, 1.2], "max": [0.75, half_drum + 0.13, 1.4]},
        # rear frame: engine hood over the axle, cab near the joint
        {"body": "rear", "min": [rear_x - 1.0, -0.8, 0.55], "max": [-0.25, 0.8, 1.55]},
        {"body": "rear", "min": [-1.55, -0.75, 1.55], "max": [-0.3, 0.75, 2.95]},
    ]
    wheels = [
        {
            "body": "front",
            "centre": vehicle.drum_centre.tolist(),
            "radius": DRUM.radius_m,
            "width": DRUM.width_m,
        },
        *(
            {"body": "rear", "centre": c.tolist(), "radius": REAR_WHEEL.radius_m, "width": REAR_WHEEL.width_m}
            for c in vehicle.rear_wheel_centres
        ),
    ]
    # the two rigid groups are posed at the drum centre (front) and at the joint (rear)
    return {
        "origins": {"front": vehicle.drum_centre.tolist(), "rear": vehicle.joint.tolist()},
        "boxes": boxes,
        "wheels": wheels,
    }


def _label(replay: Replay, duplicate: bool) -> str:
    name = str(replay.meta["policy"])
    return f"{name} ({replay.path.stem})" if duplicate else name


def run_data(replay: Replay, label: str, colour: str) -> dict:
    """Per-step poses and signals of one trajectory (flat lists, rounded)."""
    a = replay.arrays
    dt = float(replay.meta["dt_s"])
    drum_axes = a["front_axes"]
    # path traced at the ground under the drum centre (centre minus one radius along the body's z)
    trace = np.vstack([a["start_pos"][None], a["drum_pos"]]) - DRUM.radius_m * np.vstack(
        [drum_axes[:1, :, 2], drum_axes[:, :, 2]]
    )
    spin_angle = np.cumsum(a["wheel_spin"] * dt, axis=0)  # rolling angle of drum, rear left, rear right
    return {
        "label": label,
        "colour": colour,
        "outcome": str(replay.meta["outcome"]),
        "steps": int(a["time_s"].shape[0]),
        "time_s": _rounded(a["time_s"]),
        "drum": _rounded(a["drum_pos"].ravel()),
        "joint": _rounded(a["joint_pos"].ravel()),
        # rotation matrices row-major, columns = body axes in the world
        "front_axes": np.round(a["front_axes"].reshape(-1), 4).tolist(),
        "rear_axes": np.round(a["rear_axes"].reshape(-1), 4).tolist(),
        "spin_angle": _rounded(spin_angle.ravel()),
        "trace": _rounded(trace.ravel()),
        "climb_height_m": _rounded(a["climb_height"]),
        "mu_eff": np.round(a["mu_eff"], 4).tolist(),
        "drum_slip": _rounded(a["wheel_slip"][:, 0]),
        "rear_slip": _rounded(a["wheel_slip"][:, 1:].ravel()),
        "articulation_deg": np.round(np.degrees(a["articulation"]), 2).tolist(),
        "sinkage_m": _rounded(a["drum_sinkage"]),
    }


def scene_data(replays: list[Replay]) -> dict:
    """Everything the page draws, as JSON-ready values."""
    scenario_id = replays[0].meta["scenario"]
    names = [str(r.meta["policy"]) for r in replays]
    runs = [
        run_data(r, _label(r, names.count(n) > 1), RUN_COLOURS[i % len(RUN_COLOURS)])
        for i, (r, n) in enumerate(zip(replays, names, strict=True))
    ]
    return {
        "title": f"{scenario_id}: " + ", ".join(f"{r['label']} ({r['outcome']})" for r in runs),
        "dt_s": float(replays[0].meta["dt_s"]),
        "terrain": terrain_data(scenario_id, replays[0].meta),
        "vehicle": vehicle_drawing(),
        "runs": runs,
    }


# ---- the page --------------------------------------------------------------------------------------------


def _asset(name: str) -> str:
    return (resources.files("mudpit.experiments.viewer") / "assets" / name).read_text(encoding="utf-8")


def _module_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode("utf-8")).decode("ascii")


def _import_map() -> str:
    """three.js's modules as data URLs under the names the viewer imports.

    A module loaded from a data URL cannot resolve relative imports, so the WebGL module's import of
    its core is renamed to a bare specifier that the map resolves."""
    module = _asset("three.module.min.js")
    relative = '"./three.core.min.js"'
    if module.count(relative) != 2:  # its import and its re-export: a new three.js must be checked
        raise RuntimeError(f"vendored three.module.min.js no longer imports {relative} twice")
    imports = {
        "three/core": _module_url(_asset("three.core.min.js")),
        "three": _module_url(module.replace(relative, '"three/core"')),
        "three/addons/controls/OrbitControls.js": _module_url(_asset("OrbitControls.js")),
    }
    return json.dumps({"imports": imports})


def _script_safe(text: str) -> str:
    """Text that cannot close the <script> element it is inlined into."""
    return text.replace("</", "<\\/")


def page_html(scene: dict) -> str:
    html = _asset("viewer.html")
    for placeholder, value in (
        ("{{TITLE}}", scene["title"].replace("&", "&amp;").replace("<", "&lt;")),
        ("{{IMPORT_MAP}}", _import_map()),
        ("{{SCENE_JSON}}", _script_safe(json.dumps(scene, separators=(",", ":")))),
        ("{{VIEWER_JS}}", _script_safe(_asset("viewer.js"))),
    ):
        html = html.replace(placeholder, value)
    return html


def write_html(trajectory_paths, out) -> Path:
    """The self-contained replay page of one or more trajectories on one pit; returns its path."""
    return atomic_write_text(out, page_html(scene_data(load_replays(trajectory_paths))))


# ---- headless Chromium and videos -------------------------------------------------------------------


def chromium_paths() -> tuple[str, str]:
    """(browser, driver) executables; ``RuntimeError`` naming what to install when one is missing."""
    browsers = map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))
    browser = next((p for p in browsers if p), None)
    driver = shutil.which("chromedriver")
    if browser is None or driver is None:
        raise RuntimeError(
            "rendering needs Chromium and its driver (Debian: apt-get install chromium chromium-driver); "
            f"found browser={browser}, chromedriver={driver}"
        )
    return browser, driver


@contextlib.contextmanager
def _exec_only_fork():
    """Silence JAX's warning on fork for a subprocess that execs at once (chromedriver, ffmpeg): no
    Python runs in the child, so the deadlock it warns of cannot happen."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        yield


@contextlib.contextmanager
def headless_chromium(width_px: int = 1400, height_px: int = 900):
    """A Selenium WebDriver on headless Chromium with software WebGL; the browser's console is kept
    (``driver.get_log("browser")``)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser, driver_path = chromium_paths()
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for flag in (
        "--headless=new",
        "--no-sandbox",  # CI runs as root
        "--disable-dev-shm-usage",
        # no GPU here: WebGL through SwiftShader, which Chromium only allows when asked
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        f"--window-size={width_px},{height_px}",
        "--hide-scrollbars",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    with _exec_only_fork():
        driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def open_page(driver, html_path, timeout_s: float = 60.0) -> None:
    """Load a replay page and wait until its scene has drawn; a page error is raised with its text."""
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(Path(html_path).resolve().as_uri())
    drawn_or_failed = "return (window.mudpitViewer && window.mudpitViewer.ready) || window.mudpitError"
    try:
        WebDriverWait(driver, timeout_s).until(lambda d: d.execute_script(drawn_or_failed))
    except TimeoutException:
        log = [e["message"] for e in driver.get_log("browser")]
        raise RuntimeError(f"the replay page did not draw within {timeout_s:.0f} s; console: {log}") from None
    error = driver.execute_script("return window.mudpitError || null")
    if error:
        raise RuntimeError(f"the replay page failed: {error}")


def _parse_size(size: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise ValueError(f"video size must read WIDTHxHEIGHT, e.g. 1280x720, got {size!r}") from None
    if not (16 <= w <= 3840 and 16 <= h <= 2160) or w % 2 or h % 2:
        raise ValueError(f"video size must be even and within 16x16 .. 3840x2160, got {size!r}")
    return w, h


def video_settings(out, camera: str = "iso", fps: float = 10.0, size: str | None = None) -> tuple[int, int]:
    """(width, height) of the video :func:`write_video` renders into ``out``; ``ValueError`` for a file
    type, camera, frame rate or size it cannot render, so that a caller can ask before any work."""
    kind = Path(out).suffix.lower()
    if kind not in VIDEO_KINDS:
        raise ValueError(f"video file must end in {' or '.join(VIDEO_KINDS)}, got {Path(out).name!r}")
    if camera not in CAMERAS:
        raise ValueError(f"unknown camera {camera!r}; valid cameras: {', '.join(CAMERAS)}")
    if not 1.0 <= fps <= 60.0:
        raise ValueError(f"fps must lie in [1, 60], got {fps}")
    return _parse_size(size or ("1280x720" if kind == ".mp4" else "640x360"))


def write_video(
    trajectory_paths, out, camera: str = "iso", fps: float = 10.0, size: str | None = None
) -> Path:
    """Render the replay from ``camera`` (one of ``CAMERAS``) into ``out`` (.mp4 or .gif); returns its path.

    ``fps`` 10 is real time (one frame per 0.1 s control step). ``size`` WIDTHxHEIGHT defaults to
    1280x720 for MP4 and 640x360 for GIF (a GIF stores every frame uncompressed by time)."""
    out = Path(out)
    kind = out.suffix.lower()
    width, height_px = video_settings(out, camera, fps, size)
    scene = scene_data(load_replays(trajectory_paths))
    import imageio.v3 as iio
    from PIL import Image

    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "replay.html"
        page.write_text(page_html(scene), encoding="utf-8")
        frames = []
        with headless_chromium() as driver:
            open_page(driver, page)
            count = driver.execute_script(
                "return mudpitViewer.prepareCapture(arguments[0], arguments[1], arguments[2])",
                width,
                height_px,
                camera,
            )
            for i in range(count):
                url = driver.execute_script("return mudpitViewer.capture(arguments[0])", i)
                data = base64.b64decode(url.split(",", 1)[1])
                frames.append(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")))
        encoded = Path(tmp) / f"video{kind}"
        if kind == ".mp4":
            # H.264 in yuv420p needs even sides only (checked above): no resize to ffmpeg's default 16
            with _exec_only_fork():
                iio.imwrite(
                    encoded, np.stack(frames), plugin="FFMPEG", fps=fps, codec="libx264", macro_block_size=2
                )
        else:
            iio.imwrite(encoded, np.stack(frames), duration=1000.0 / fps, loop=0)
        return atomic_write_bytes(out, encoded.read_bytes())
