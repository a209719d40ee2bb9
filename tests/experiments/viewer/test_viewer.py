"""`mudpit view`: recorded poses, the trajectory file's checks, the replay page in a real headless
Chromium, videos, and Gymnasium's RecordVideo on the rgb_array renderer."""

import io
import json
import re
import shutil

import gymnasium
import numpy as np
import pytest

import mudpit.env  # noqa: F401  (registers MudPitEscape-v0)
from mudpit.agents.policy import RandomPolicy
from mudpit.cli import main
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.evaluation.rollout import (
    TRAJECTORY_FORMAT_VERSION,
    read_trajectory,
    record_trajectories,
    write_trajectory,
)
from mudpit.experiments.viewer import page as viewer
from mudpit.terrain.pit import height
from mudpit.terrain.scenarios import get_scenario
from mudpit.vehicle.multibody import rot_x, rot_z
from mudpit.vehicle.params import VehicleParams
from tests.helpers import EASY

HAS_CHROMIUM = shutil.which("chromedriver") is not None and any(
    shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
)
needs_chromium = pytest.mark.skipif(
    not HAS_CHROMIUM, reason="Chromium or chromedriver is not installed (.ci/run installs both)"
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The random policy's episode on the easy pit, as a trajectory file (it steers both ways, which
    the pose checks need; the recovery heuristic drives these pits straight)."""
    params = MudPitEnv(scenario_ids=[EASY]).default_params
    out = tmp_path_factory.mktemp("recorded")
    (path,) = record_trajectories(params, RandomPolicy(), (), [EASY], out, label="random")
    return path


@pytest.fixture(scope="module")
def two_runs(recorded, tmp_path_factory):
    """Two trajectories on one pit: the recorded one, and it again cut at two thirds of its steps under
    another label (two policies' runs differ in length and in where they stop)."""
    arrays, meta = read_trajectory(recorded)
    cut = 2 * len(arrays["time_s"]) // 3
    short = {k: (v if k == "start_pos" else v[:cut]) for k, v in arrays.items()}
    out = tmp_path_factory.mktemp("two")
    other = write_trajectory(out / "other.npz", short, {**meta, "policy": "stopped early", "steps": cut})
    return [recorded, other]


def _resized(recorded, tmp_path, steps: int, label: str):
    """The recorded trajectory cut or repeated to ``steps`` steps: a file's size depends on its step
    count, not on what the machine did, and a short one keeps a video test quick."""
    arrays, meta = read_trajectory(recorded)
    rows = np.arange(steps) % len(arrays["time_s"])
    resized = {k: (v if k == "start_pos" else v[rows]) for k, v in arrays.items()}
    resized["time_s"] = 0.1 * np.arange(1, steps + 1)
    return write_trajectory(tmp_path / f"{label}.npz", resized, {**meta, "policy": label, "steps": steps})


# ---- the recorded poses -------------------------------------------------------------------------------


def test_recorded_poses_are_the_rigid_two_body_machine(recorded):
    a, meta = read_trajectory(recorded)
    assert meta["scenario"] == EASY and meta["policy"] == "random" and meta["steps"] == len(a["time_s"])
    vp = VehicleParams()
    r_f, r_r = a["front_axes"], a["rear_axes"]
    eye = np.broadcast_to(np.eye(3), r_f.shape)
    for r in (r_f, r_r):  # proper rotations
        np.testing.assert_allclose(np.swapaxes(r, 1, 2) @ r, eye, atol=1e-4)
        np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-4)
    # the joint and the drum are fixed in the front frame, the rear wheels in the rear frame
    joint = a["drum_pos"] + np.einsum("tij,j->ti", r_f, vp.joint - vp.drum_centre)
    np.testing.assert_allclose(a["joint_pos"], joint, atol=1e-4)
    wheels = a["joint_pos"][:, None] + np.einsum("tij,wj->twi", r_r, vp.rear_wheel_centres - vp.joint)
    np.testing.assert_allclose(a["rear_wheel_pos"], wheels, atol=1e-4)
    # R_r = R_f Rz(-delta) Rx(psi): the recorded axes and the recorded joint angles agree
    relative = np.swapaxes(r_f, 1, 2) @ r_r
    expected = np.stack(
        [np.asarray(rot_z(-d) @ rot_x(p)) for d, p in zip(a["articulation"], a["oscillation"], strict=True)]
    )
    np.testing.assert_allclose(relative, expected, atol=1e-4)
    assert np.ptp(a["articulation"]) > np.radians(3.0)  # the policy steers: the check is not vacuous
    # the drum rides on the pit surface: its centre one radius above the ground, less its sinkage
    ground = np.asarray(height(get_scenario(EASY).pit, a["drum_pos"][:, :2]))
    clearance = a["drum_pos"][:, 2] - ground
    radius = float(vp.drum_centre[2])
    assert np.all(np.abs(clearance - (radius - a["drum_sinkage"])) < 0.08)
    assert a["wheel_slip"].shape == a["wheel_spin"].shape == (len(a["time_s"]), 3)


# ---- the trajectory file is refused when it cannot be replayed ---------------------------------------------


def test_missing_truncated_and_other_version_files_are_refused(recorded, tmp_path, capsys):
    with pytest.raises(ValueError, match="does not exist"):
        read_trajectory(tmp_path / "none.npz")
    data = recorded.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        read_trajectory(tmp_path / "cut.npz")
    with np.load(recorded, allow_pickle=False) as z:
        entries = {k: z[k] for k in z.files}
    np.savez(tmp_path / "v1.npz", **{k: v for k, v in entries.items() if k != "format_version"})
    with pytest.raises(ValueError, match="no format version"):
        read_trajectory(tmp_path / "v1.npz")
    np.savez(tmp_path / "v9.npz", **{**entries, "format_version": np.int32(9)})
    with pytest.raises(ValueError, match=f"version 9, this mudpit reads version {TRAJECTORY_FORMAT_VERSION}"):
        read_trajectory(tmp_path / "v9.npz")
    np.savez(tmp_path / "nopose.npz", **{k: v for k, v in entries.items() if k != "rear_axes"})
    with pytest.raises(ValueError, match="lacks the entries \\['rear_axes'\\]"):
        read_trajectory(tmp_path / "nopose.npz")
    nan = dict(entries, front_axes=np.where(True, np.nan, entries["front_axes"]))
    np.savez(tmp_path / "nan.npz", **nan)
    with pytest.raises(ValueError, match="front_axes holds non-finite values"):
        read_trajectory(tmp_path / "nan.npz")
    # the command line refuses them with the message and writes nothing
    out = tmp_path / "page.html"
    assert main(["view", str(tmp_path / "cut.npz"), "--out", str(out)]) == 2
    assert "truncated or corrupt" in capsys.readouterr().err and not out.exists()
    assert main(["view", str(recorded)]) == 2
    assert "--out FILE.html, --video" in capsys.readouterr().err


def test_trajectories_of_different_pits_are_refused(recorded, tmp_path):
    arrays, meta = read_trajectory(recorded)
    other = write_trajectory(tmp_path / "other.npz", arrays, {**meta, "scenario": "train-mu0.35-b1.0-d0.08"})
    with pytest.raises(ValueError, match="differ in scenario"):
        viewer.write_html([recorded, other], tmp_path / "page.html")
    # a pit that is no longer the one this mudpit builds for that id
    moved = write_trajectory(tmp_path / "moved.npz", arrays, {**meta, "noise_seed": meta["noise_seed"] + 1})
    with pytest.raises(ValueError, match="noise_seed"):
        viewer.write_html([moved], tmp_path / "page.html")
    assert not (tmp_path / "page.html").exists()


def test_files_that_hold_no_replayable_trajectory_are_refused_in_one_line(recorded, tmp_path, capsys):
    """An .npy renamed .npz, text where numbers belong (arrays or metadata), no steps, a clock that runs
    backwards: `mudpit view` names the file's problem in one line and writes no page."""
    arrays, meta = read_trajectory(recorded)
    np.save(tmp_path / "drum.npy", arrays["drum_pos"])
    renamed = (tmp_path / "drum.npy").rename(tmp_path / "renamed.npz")
    no_steps = {k: (v if k == "start_pos" else v[:0]) for k, v in arrays.items()}
    written = [
        ("text", {**arrays, "mu_eff": arrays["mu_eff"].astype(str)}, meta, "['mu_eff'] hold text"),
        ("dt", arrays, {**meta, "dt_s": "0.1"}, "['dt_s'] are of the wrong type"),
        ("depth", arrays, {**meta, "depth_m": "deep"}, "'deep', not a number"),
        ("none", no_steps, meta, "holds no steps"),
        ("back", {**arrays, "time_s": arrays["time_s"][::-1]}, meta, "time_s does not increase"),
    ]
    cases = {renamed: "a single array (an .npy file renamed?)"}
    cases.update({write_trajectory(tmp_path / f"{n}.npz", a, m): why for n, a, m, why in written})
    page = tmp_path / "page.html"
    for path, problem in cases.items():
        assert main(["view", str(path), "--out", str(page)]) == 2
        out, err = capsys.readouterr()
        assert problem in err and len(err.strip().splitlines()) == 1 and out == "", err
    assert not page.exists()


def test_a_corrupt_file_and_an_episode_log_are_refused_without_advice_to_unpickle(tmp_path, capsys):
    """Issue 36, 8 and 9: numpy's refusal of a file that is no NumPy file advised loading it "unsafely
    ... pickle.load()", and an episode log was called a trajectory "written before version 2"."""
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x80\x04this is not numpy at all" * 8)
    log = tmp_path / "episodes.npz"
    np.savez(log, seed=np.zeros(3, np.int32), episode_return=np.ones(3))
    page = tmp_path / "page.html"
    for path, problem in ((garbage, "not a NumPy file of arrays"), (log, "is not a trajectory")):
        assert main(["view", str(path), "--out", str(page)]) == 2
        err = capsys.readouterr().err
        assert problem in err and "pickle" not in err.lower() and len(err.strip().splitlines()) == 1, err
        assert "version" not in err
    assert not page.exists()


def test_a_video_that_cannot_be_rendered_is_refused_before_the_page_is_written(tmp_path, capsys):
    """The camera, file type, frame rate and size of --video (and the browser it needs) are checked
    before anything is read or written: the trajectory here does not even exist."""
    page = tmp_path / "page.html"
    argv = ["view", str(tmp_path / "t.npz"), "--out", str(page)]
    with pytest.raises(SystemExit) as exit:
        main([*argv, "--video", str(tmp_path / "v.mp4"), "--camera", "drone"])
    assert exit.value.code == 2 and "invalid choice: 'drone'" in capsys.readouterr().err
    refused = [
        (["--video", str(tmp_path / "v.avi")], "must end in .mp4 or .gif"),
        (["--video", str(tmp_path / "v.mp4"), "--fps", "0"], "fps must lie in [1, 60]"),
        (["--video", str(tmp_path / "v.gif"), "--size", "321x180"], "even"),
    ]
    if not HAS_CHROMIUM:
        refused.append((["--video", str(tmp_path / "v.mp4")], "rendering needs Chromium"))
    for extra, problem in refused:
        assert main([*argv, *extra]) == 2
        assert problem in capsys.readouterr().err
    assert not page.exists() and not list(tmp_path.iterdir())


# ---- the page -------------------------------------------------------------------------------------------


def test_page_is_self_contained_and_small(recorded, tmp_path):
    one = viewer.write_html([_resized(recorded, tmp_path, 256, "T_max")], tmp_path / "one.html")
    four = [_resized(recorded, tmp_path, 256, f"policy{k}") for k in range(4)]
    page4 = viewer.write_html(four, tmp_path / "four.html")
    assert one.stat().st_size < 5e6 and page4.stat().st_size < 8e6
    html = page4.read_text(encoding="utf-8")
    # no asset from outside: no external script, style, image or font reference
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "<link" not in html and "@import" not in html
    scene = json.loads(re.search(r'id="scene-data">(.*?)</script>', html, re.S).group(1))
    assert [r["steps"] for r in scene["runs"]] == [256] * 4
    assert len({r["colour"] for r in scene["runs"]}) == 4  # each trajectory its own colour
    assert scene["terrain"]["mu_range"][0] < 0.70 < scene["terrain"]["mu_range"][1]


@pytest.fixture(scope="module")
def browser():
    with viewer.headless_chromium(1200, 800) as driver:
        yield driver


def _screen(driver):
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")).astype(int)


def _severe(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


@needs_chromium
def test_page_draws_in_chromium_and_the_slider_moves_the_scene(browser, two_runs, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    page = viewer.write_html(two_runs, tmp_path / "replay.html")
    viewer.open_page(browser, page)
    rect = browser.execute_script(
        "const r = view.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]"
    )
    x0, y0, w, h = (int(v) for v in rect)
    assert w > 400 and h > 400
    scale = _screen(browser).shape[1] / browser.execute_script("return window.innerWidth")
    crop = lambda img: img[int(y0 * scale) : int((y0 + h) * scale), int(x0 * scale) : int((x0 + w) * scale)]  # noqa: E731
    before = crop(_screen(browser))
    background = np.array([0xE9, 0xED, 0xF2])
    drawn = np.any(np.abs(before - background) > 12, axis=-1).mean()
    assert drawn > 0.3, f"only {drawn:.0%} of the 3-D area differs from the background"

    slider = browser.find_element(By.ID, "slider")
    slider.send_keys(Keys.END)  # as a user would: keyboard on the focused slider
    assert browser.execute_script("return Number(slider.value)") == int(slider.get_attribute("max")) > 10
    after = crop(_screen(browser))
    moved = np.any(np.abs(after - before) > 12, axis=-1).mean()
    assert moved > 0.005, f"moving the slider changed only {moved:.2%} of the 3-D area"
    assert "t = " in browser.find_element(By.ID, "clock").text

    # the legend hides the trajectories
    for box in browser.find_elements(By.CSS_SELECTOR, "#legend input"):
        box.click()
    hidden = crop(_screen(browser))
    assert np.any(np.abs(hidden - after) > 12, axis=-1).mean() > 0.01
    assert browser.execute_script("return window.mudpitError || null") is None
    assert not _severe(browser), _severe(browser)


# ---- videos -----------------------------------------------------------------------------------------------


@needs_chromium
@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_video_renders_one_frame_per_step(recorded, tmp_path, suffix):
    import imageio.v3 as iio

    short = _resized(recorded, tmp_path, 24, "random")
    out = viewer.write_video([short], tmp_path / f"replay{suffix}", camera="follow", size="320x180")
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 24 and frames.shape[1:3] == (180, 320)
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 1.0  # the camera follows
    with pytest.raises(ValueError, match=r"must end in \.mp4 or \.gif"):
        viewer.write_video([recorded], tmp_path / "replay.avi")
    with pytest.raises(ValueError, match="unknown camera"):
        viewer.write_video([recorded], tmp_path / "replay.gif", camera="drone")


def test_gymnasium_record_video_writes_the_rgb_array_frames(tmp_path):
    import imageio.v3 as iio
    from gymnasium.wrappers import RecordVideo

    env = gymnasium.make("MudPitEscape-v0", scenario_ids=[EASY], render_mode="rgb_array")
    folder = tmp_path / "videos"  # a new folder: RecordVideo warns when it writes into an existing one
    env = RecordVideo(env, str(folder), episode_trigger=lambda episode: True, disable_logger=True)
    env.reset(seed=0)
    for _ in range(4):
        env.step(np.array([0.0, 1.0], np.float32))
    env.close()
    (video,) = folder.glob("*.mp4")
    frames = iio.imread(video, index=None)
    assert frames.shape[0] == 5 and frames.shape[1:3] == (480, 480)  # the reset frame and four steps
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).max() > 50  # the machine moved


def test_video_writer_refuses_bad_sizes(recorded, tmp_path):
    with pytest.raises(ValueError, match="WIDTHxHEIGHT"):
        viewer.write_video([recorded], tmp_path / "v.mp4", size="big")
    with pytest.raises(ValueError, match="even"):
        viewer.write_video([recorded], tmp_path / "v.mp4", size="321x180")
    assert not list(tmp_path.iterdir())
