"""`mudpit reproduce`: the plans, resume after a kill -9, refusal of foreign runs and plans, the report call,
and the trainings as Ray tasks. Trainings are test_train.py's tiny TAMPO (T_max 16, 8 envs x 16 steps), so
they share its compiled programs through the persistent cache."""

import dataclasses
import importlib.machinery
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from mudpit.experiments import reproduce
from mudpit.experiments.store import checkpoint
from mudpit.experiments.training.presets import read_preset, shipped_presets
from tests.experiments.tinyrun import RUN_T_MAX, SMALL, TRAIN_SCENARIOS

TINY = {"scenario_ids": TRAIN_SCENARIOS, "t_max": RUN_T_MAX, "config": tuple(SMALL.items())}
#: 128 steps per iteration in chunks of two (tinyrun.py's run, so both share its compiled training): "first"
#: is 4 iterations, "second" 24 in 12 chunks, so the second is killed between two of its checkpoints.
FIRST = reproduce.Training("first", "tampo", "full", (0, 1), 32, chunk_iterations=2, **TINY)
SECOND = reproduce.Training("second", "tampo", "full", (2, 3), 192, chunk_iterations=2, **TINY)
TINY_PLAN = reproduce.Plan("tiny", (FIRST, SECOND))
ITERATIONS = {"first": 4, "second": 24}


def test_full_plan_is_section_4():
    plan = reproduce.full_plan()
    by_name = {t.name: t for t in plan.trainings}
    assert list(by_name)[:4] == ["tampo", "sac", "ppo", "ddpg"]
    assert all(by_name[a].seeds == (0, 1, 2, 3, 4) for a in ("tampo", "sac", "ppo", "ddpg"))
    ablations = {"tampo-no-uncertainty", "tampo-no-progress", "tampo-no-terrain", "tampo-fixed-alpha"}
    probes = {"tampo-alpha_0-0.05", "tampo-alpha_0-0.8", "tampo-clip_eps-0.1", "tampo-clip_eps-0.3"}
    assert set(by_name) - {"tampo", "sac", "ppo", "ddpg"} == ablations | probes
    assert all(len(by_name[a].seeds) >= 3 and by_name[a].algo == "tampo" for a in ablations | probes)
    assert by_name["tampo-clip_eps-0.1"].command("out/runs") == (
        "mudpit train --algo tampo --seeds 0,1,2 --episodes 10000 --set clip_eps=0.1 "
        "--out out/runs/tampo-clip_eps-0.1"
    )
    assert {t.episodes for t in plan.trainings} == {10_000}
    assert all(t.is_command_line for t in plan.trainings)
    assert by_name["tampo-no-terrain"].command("out/runs") == (
        "mudpit train --algo tampo --variant no-terrain --seeds 0,1,2 --episodes 10000 "
        "--out out/runs/tampo-no-terrain"
    )


def test_quick_plan_has_the_algorithms_and_ablations_on_a_small_budget():
    full, quick = reproduce.full_plan(), reproduce.quick_plan()
    strip = lambda t: (t.name, t.algo, t.variant)  # noqa: E731
    assert [strip(t) for t in quick.trainings] == [strip(t) for t in full.trainings if not t.config]
    assert all(t.episodes < 1000 and len(t.seeds) >= 1 for t in quick.trainings)


def test_plan_round_trips_through_json_and_bad_plans_are_refused(tmp_path):
    assert reproduce.Plan.from_dict(json.loads(json.dumps(TINY_PLAN.to_dict()))) == TINY_PLAN
    with pytest.raises(reproduce.ReproduceError, match="distinct names"):
        reproduce.Plan("twice", (FIRST, FIRST))
    with pytest.raises(reproduce.ReproduceError, match="variant 'no-terrain' is not one of sac"):
        reproduce.Training("x", "sac", "no-terrain", (0,), 10)
    with pytest.raises(reproduce.ReproduceError, match="unknown algorithm"):
        reproduce.Training("x", "td3", "full", (0,), 10)
    bad = tmp_path / "plan.json"
    bad.write_text('{"format": 1, "trainings": [{"name": "x", "algo": "ppo", "colour": 1}]}')
    with pytest.raises(reproduce.ReproduceError, match=f"plan file {bad}.*keys"):
        reproduce.read_plan(bad)
    bad.write_text("{not json")
    with pytest.raises(reproduce.ReproduceError, match="unreadable"):
        reproduce.read_plan(bad)


def _iterations(run_dir) -> int:
    return int(checkpoint.read_metadata(run_dir)["iterations"])


def _worker_env() -> dict:
    """This process's environment (its compilation cache and device count: tests/conftest.py), for
    child processes and Ray workers."""
    return dict(os.environ)


def _reproduce_process(plan_file, out, log):
    cmd = [sys.executable, "-m", "mudpit.cli", "reproduce", "--plan", str(plan_file), "--out", str(out)]
    with open(log, "w") as f:  # a file, not a pipe: a full pipe would block the child
        return subprocess.Popen(
            [*cmd, "--no-report", "--no-estimate"], stdout=f, stderr=subprocess.STDOUT, env=_worker_env()
        )


@pytest.fixture(scope="module")
def killed_and_rerun(tmp_path_factory):
    """A reproduce killed (SIGKILL) while its second training runs, after its first finished; then rerun."""
    out = tmp_path_factory.mktemp("reproduce")
    plan_file = out.parent / f"{out.name}-plan.json"
    plan_file.write_text(json.dumps(TINY_PLAN.to_dict()))
    first_dir, second_dir = out / "runs" / "first", out / "runs" / "second"
    logs = [out.parent / f"{out.name}-{i}.log" for i in (1, 2)]
    proc = _reproduce_process(plan_file, out, logs[0])
    deadline = time.monotonic() + 600
    try:
        while not (checkpoint.exists(second_dir) and _iterations(second_dir) >= 1):
            assert proc.poll() is None, logs[0].read_text()
            assert time.monotonic() < deadline, "the second training never wrote a checkpoint"
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    killed_at = _iterations(second_dir)
    first_meta = (first_dir / checkpoint.METADATA).read_bytes()
    rerun = _reproduce_process(plan_file, out, logs[1])
    rerun.wait(timeout=600)
    output = logs[1].read_text()
    assert rerun.returncode == 0, output
    return out, killed_at, first_meta, output


def test_reproduce_resumes_after_a_kill(killed_and_rerun):
    out, killed_at, first_meta, output = killed_and_rerun
    assert 1 <= killed_at < ITERATIONS["second"], "killed while the second training ran"
    assert "first: finished" in output and "skipped" in output
    assert "second: resuming" in output
    assert (out / "runs" / "first" / checkpoint.METADATA).read_bytes() == first_meta  # not retrained
    for t in TINY_PLAN.trainings:
        meta = checkpoint.read_metadata(out / "runs" / t.name)
        assert meta["iterations"] == ITERATIONS[t.name]
        assert meta["env_steps_per_seed"] == t.episodes * t.t_max  # the whole budget
        assert meta["run"]["seeds"] == list(t.seeds)
    assert reproduce.read_plan(out / reproduce.PLAN_FILE) == TINY_PLAN


def test_another_plan_into_the_same_directory_is_refused(killed_and_rerun):
    out = killed_and_rerun[0]
    other = reproduce.Plan("tiny", (FIRST, dataclasses.replace(SECOND, episodes=64)))
    with pytest.raises(reproduce.ReproduceError, match=r"started with the 'tiny' plan .*another --out"):
        reproduce.reproduce(other, out, report=False)


def test_a_run_directory_of_another_training_is_refused(killed_and_rerun, tmp_path):
    shutil.copytree(killed_and_rerun[0] / "runs" / "first", tmp_path / "runs" / "first")
    other_seeds = reproduce.Plan("tiny", (dataclasses.replace(FIRST, seeds=(0, 2)),))
    refusal = r"runs/first holds another training .*seeds \[0, 1\].*\[0, 2\]"
    with pytest.raises(reproduce.ReproduceError, match=refusal):
        reproduce.reproduce(other_seeds, tmp_path, report=False)
    assert not (tmp_path / reproduce.PLAN_FILE).exists()  # nothing recorded for a refused plan


def test_the_report_is_written_from_the_runs(killed_and_rerun, monkeypatch, tmp_path):
    """Every training done, reproduce calls write_report(runs_dir=DIR/runs, out_dir=DIR/report). The report
    module is another part of the package; its own tests cover what it writes."""
    out = tmp_path / "done"
    shutil.copytree(killed_and_rerun[0], out)
    calls = []
    report = types.ModuleType("mudpit.experiments.report")
    report.__spec__ = importlib.machinery.ModuleSpec(report.__name__, None)
    report.write_report = lambda **kw: calls.append(kw) or kw["out_dir"] / "report.md"
    monkeypatch.setitem(sys.modules, report.__name__, report)
    lines = []
    result = reproduce.reproduce(TINY_PLAN, out, show_progress=False, echo=lines.append)
    assert result["trainings"] == {"first": "skipped", "second": "skipped"}
    assert calls == [{"runs_dir": out / "runs", "out_dir": out / "report", "progress": False}]
    assert lines[-1] == f"report: {out / 'report' / 'report.md'}"


def test_the_estimate_measures_what_is_left_to_train(killed_and_rerun, tmp_path):
    """A training not yet run is measured and scaled to its whole budget, a finished one counts 0, and the
    estimate is written beside the plan."""
    out = tmp_path / "half"
    shutil.copytree(killed_and_rerun[0] / "runs" / "first", out / "runs" / "first")
    lines = []
    result = reproduce.estimate_plan(TINY_PLAN, out, iterations=1, echo=lines.append)
    first, second = result["trainings"]
    assert first == {"name": "first", "remaining_iterations": 0, "predicted_s": 0.0}
    assert second["remaining_iterations"] == ITERATIONS["second"] and second["seeds"] == 2
    # 24 iterations in 12 chunks of 2, all one length: one compile, 24 iterations, 12 writes
    expected = second["compile_s"] + 24 * second["iteration_s"] + 12 * second["write_s"]
    assert second["predicted_s"] == pytest.approx(expected, abs=0.2)
    assert second["iteration_s"] > 0.0 and result["predicted_s"] == second["predicted_s"]
    assert json.loads((out / "estimate.json").read_text()) == result
    assert lines[0] == "first: finished, 0 s" and lines[-1].startswith("estimate: ")


def test_without_the_report_module_nothing_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(reproduce.ReproduceError, match="--no-report"):
        reproduce.reproduce(TINY_PLAN, tmp_path)
    assert not any(tmp_path.iterdir())


@pytest.mark.slow  # 5.5 min on this 2-core CPU under load: Ray's start, then each worker builds its world
def test_trainings_run_as_ray_tasks(tmp_path):
    ray = pytest.importorskip("ray")
    plan = reproduce.Plan("tiny-ray", (FIRST, dataclasses.replace(SECOND, episodes=64)))
    ray.init(num_cpus=2, include_dashboard=False, runtime_env={"env_vars": _worker_env()})
    try:
        lines = []
        result = reproduce.reproduce(plan, tmp_path, report=False, ray=True, echo=lines.append)
    finally:
        ray.shutdown()
    for t in plan.trainings:
        assert result["trainings"][t.name]["env_steps_per_seed"] == t.episodes * t.t_max
        assert checkpoint.read_metadata(tmp_path / "runs" / t.name)["env_steps_per_seed"] == t.episodes * 16
    assert sum("done" in line for line in lines) == 2


def test_the_status_reads_what_is_done_beside_the_estimate(killed_and_rerun, tmp_path):
    """Without training anything: a finished training's iterations, wall time and per-seed training S.R.
    (the last 500 episodes of its own log), a missing one as new, the estimate's prediction beside them."""
    out = tmp_path / "half"
    shutil.copytree(killed_and_rerun[0] / "runs" / "first", out / "runs" / "first")
    estimate = {"plan": "tiny", "trainings": [{"name": "second", "predicted_s": 12.5}], "predicted_s": 12.5}
    (out / "estimate.json").write_text(json.dumps(estimate))
    first, second = reproduce.plan_status(TINY_PLAN, out)
    meta = checkpoint.read_metadata(out / "runs" / "first")
    with np.load(out / "runs" / "first" / "episodes.npz") as log:
        own = [100 * np.mean(log["success"][log["seed"] == s][-500:]) for s in FIRST.seeds]
    assert first["status"] == "done" and first["iterations"] == first["budget_iterations"] == 4
    assert first["wall_s"] == meta["total_wall_s"] and first["success_pct"] == [round(v, 1) for v in own]
    assert second == {"name": "second", "command": SECOND.command("runs"), "status": "new",
                      "iterations": 0, "budget_iterations": 24, "wall_s": None, "predicted_s": 12.5,
                      "success_pct": []}  # fmt: skip
    assert reproduce.status_line(second).startswith("second: new, 0/24 iterations, wall - (estimate 12 s)")


def test_a_studys_estimate_scales_the_plans_measured_training_to_its_trials():
    """20 trials of 1,000 episodes on 2 seeds from a 5-seed, 10,000-episode measurement: a tenth of the
    iterations, 2/5 of the time per iteration, one compile per trial; ablations and probes have none."""
    plan = reproduce.full_plan()
    rows = [
        {
            "name": t.name,
            "seeds": len(t.seeds),
            "remaining_iterations": 320,
            "iteration_s": 1.0,
            "compile_s": 50.0,
        }
        for t in plan.trainings
    ]
    studies = reproduce.study_estimates(plan, rows)
    assert [s["algorithm"] for s in studies] == ["tampo", "sac", "ppo", "ddpg"]
    assert studies[0]["trial_s"] == pytest.approx(32 * 1.0 * 2 / 5 + 50.0)
    assert studies[0]["predicted_s"] == pytest.approx(20 * studies[0]["trial_s"])
    tuned, missing = reproduce.tuned_plan(plan)
    shipping = {a for a in ("tampo", "sac", "ppo", "ddpg") if "tuned" in shipped_presets(a)}
    assert missing == sorted({"tampo", "sac", "ppo", "ddpg"} - shipping)
    for t, before in zip(tuned.trainings, plan.trainings, strict=True):
        # a training of an algorithm with a tuned preset takes it, its own --set items on top
        preset = read_preset("tuned", t.algo)["overrides"] if t.algo in shipping else {}
        assert dict(t.config) == {**preset, **dict(before.config)}
        assert (t.name, t.algo, t.variant, t.seeds, t.episodes) == (
            before.name,
            before.algo,
            before.variant,
            before.seeds,
            before.episodes,
        )
