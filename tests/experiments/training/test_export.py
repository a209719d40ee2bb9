"""Exported policies: an export acts as its run's seeds, damaged or foreign exports are refused, an
export of the earlier one-seed format still reads, and
the shipped TAMPO policy loads in the default world and escapes an easy pit. The tiny run and its pits are
test_evaluate.py's, so the modules share the run and the compiled evaluation."""

import hashlib
import json
import shutil

import jax
import numpy as np
import pytest
from flax import serialization

from mudpit.cli import main
from mudpit.experiments.evaluation import evaluate as evaluation
from mudpit.experiments.evaluation.trained import Export, RunDirectory, evaluate_trained
from mudpit.experiments.store import export as export_files
from mudpit.experiments.training.export import export_policy
from mudpit.experiments.training.train import train
from tests.experiments.tinyrun import PITS_CSV, RUN_CHUNK, RUN_EPISODES, RUN_T_MAX, tiny_algorithm

COMMAND = "mudpit train --algo tampo --seeds 3,1 (tiny test config)"


@pytest.fixture(scope="module")
def pits(tmp_path_factory):
    path = tmp_path_factory.mktemp("pits") / "pits.csv"
    path.write_text(PITS_CSV)
    return evaluation.read_scenarios_csv(path)


@pytest.fixture(scope="module")
def export(tiny_run_dir, tmp_path_factory):
    return export_policy(
        tiny_run_dir, [1], tmp_path_factory.mktemp("export"), command=COMMAND, commit="abc123"
    )


def _same_episode(a: dict, b: dict) -> bool:
    """Equal outcomes, and equal measures up to float32 rounding: the run evaluates two seeds in one
    vmapped program and the export one, and XLA may vectorise the two batch shapes differently."""
    if a.keys() != b.keys():
        return False
    return all(
        a[k] == pytest.approx(b[k], rel=1e-5, abs=1e-6) if isinstance(a[k], float) else a[k] == b[k]
        for k in a
        if k != "seed"
    )


def test_export_acts_as_its_seed_of_the_run(tiny_run_dir, export, pits):
    trained = RunDirectory.read(tiny_run_dir)
    run = evaluate_trained(evaluation.env_params_for(pits, trained.env_config()), trained, reps=0)
    alone = evaluate_trained(
        evaluation.env_params_for(pits, Export.read(export).env_config()), Export.read(export), reps=0
    )
    mine = [e for e in run["episodes"] if e["seed"] == 1]
    assert len(alone["episodes"]) == len(mine) == len(pits)
    assert all(_same_episode(a, b) for a, b in zip(alone["episodes"], mine, strict=True))
    assert alone["seeds"] == [1] and alone["env_config"]["t_max"] == RUN_T_MAX
    assert alone["run"]["trained"]["command"] == COMMAND and alone["run"]["trained"]["commit"] == "abc123"


def test_export_of_every_seed_acts_as_the_run(tiny_run_dir, pits, tmp_path):
    """``--seeds all``: the seeds in the run's order, every episode the run's (the same batch shape, so
    bitwise), and the log the run's whole log, so the report reads it as the run."""
    out = export_policy(tiny_run_dir, None, tmp_path / "all", command=COMMAND, commit="abc123")
    trained, exported = RunDirectory.read(tiny_run_dir), Export.read(out)
    assert exported.n_seeds == trained.n_seeds == 2 and exported.episodes == trained.episodes
    run, alone = (
        evaluate_trained(evaluation.env_params_for(pits, t.env_config()), t, reps=0)
        for t in (trained, exported)
    )
    assert alone["seeds"] == run["seeds"] == [3, 1]
    assert alone["episodes"] == run["episodes"]
    log, whole = exported.training_log(), trained.training_log()
    for column in export_files.LOG_COLUMNS:
        np.testing.assert_array_equal(log[column], whole[column])


def _tiny_run_of(seeds, out, episodes=RUN_EPISODES):
    algo, env_params = tiny_algorithm()
    train(algo, env_params, seeds, episodes, out, RUN_CHUNK, show_progress=False, tensorboard=False)
    return out


def test_a_training_split_by_seed_exports_as_one(tiny_run_dir, pits, tmp_path):
    """Seeds 3 and 1 trained in two processes are the run that trained them side by side: a seed's
    training depends on its seed alone (equal up to float32 rounding, as XLA vectorises one seed and two
    differently), and their export is one training's, whether a part is merged from its run or from its
    export."""
    parts = [_tiny_run_of((s,), tmp_path / f"seed-{s}") for s in (3, 1)]
    out = export_policy(parts, None, tmp_path / "merged", command=COMMAND, commit="abc123")
    merged, joint = Export.read(out), RunDirectory.read(tiny_run_dir)
    assert merged.meta["seeds"] == [3, 1] and merged.meta["run"]["seeds"] == [3, 1]
    assert merged.meta["trained"]["episodes"] == joint.meta["episodes_per_seed"]
    env_params = evaluation.env_params_for(pits, merged.env_config())
    ours, theirs = (t.load(env_params).params for t in (merged, joint))
    for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(theirs), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
    log, whole = merged.training_log(), joint.training_log()
    for seed in (3, 1):
        np.testing.assert_array_equal(
            log["env_steps"][log["seed"] == seed], whole["env_steps"][whole["seed"] == seed]
        )
    part = export_policy(parts[1], None, tmp_path / "seed-1-export", command=COMMAND)
    from_export = export_policy(
        [parts[0], part], None, tmp_path / "from-export", command=COMMAND, commit="abc123"
    )
    assert (from_export / export_files.ACTOR_FILE).read_bytes() == (
        out / export_files.ACTOR_FILE
    ).read_bytes()
    assert (from_export / export_files.LOG_FILE).read_bytes() == (out / export_files.LOG_FILE).read_bytes()
    with pytest.raises(export_files.ExportError, match=r"holds seed\(s\) \[1\] again"):
        export_policy([tiny_run_dir, parts[1]], None, tmp_path / "twice", command=COMMAND)
    longer = _tiny_run_of((5,), tmp_path / "longer", episodes=2 * RUN_EPISODES)
    with pytest.raises(export_files.ExportError, match=r"not one training split by seed.*episodes"):
        export_policy([tiny_run_dir, longer], None, tmp_path / "other", command=COMMAND)


def test_an_export_of_format_1_reads_as_its_one_seed(export, pits, tmp_path):
    """The earlier format: ``"seed": 1``, episodes a number, the actor without a seed axis."""
    old = tmp_path / "format1"
    shutil.copytree(export, old)
    payload = json.loads((old / export_files.DESCRIPTION_FILE).read_text())
    stored = serialization.msgpack_restore((old / export_files.ACTOR_FILE).read_bytes())
    actor = serialization.msgpack_serialize(jax.tree.map(lambda x: np.asarray(x)[0], stored))
    (old / export_files.ACTOR_FILE).write_bytes(actor)
    payload = {k: v for k, v in payload.items() if k != "seeds"} | {"format": 1, "seed": 1}
    payload["trained"]["episodes"] = payload["trained"]["episodes"][0]
    payload |= {"actor_bytes": len(actor), "actor_sha256": hashlib.sha256(actor).hexdigest()}
    payload[export_files.DESCRIPTION_HASH] = export_files.description_sha256(payload)
    (old / export_files.DESCRIPTION_FILE).write_text(json.dumps(payload))
    new, earlier = Export.read(export), Export.read(old)
    assert earlier.n_seeds == 1 and earlier.episodes == new.episodes
    a, b = (
        evaluate_trained(evaluation.env_params_for(pits, e.env_config()), e, reps=0) for e in (new, earlier)
    )
    assert b["seeds"] == [1] and b["episodes"] == a["episodes"]


def test_export_holds_inference_parameters_and_its_seeds_training_log(export, tiny_run_dir):
    description = export_files.read_description(export)
    assert sorted(p.name for p in export.iterdir()) == sorted(
        [export_files.ACTOR_FILE, export_files.LOG_FILE, export_files.DESCRIPTION_FILE]
    )
    assert description["actor_bytes"] == (export / export_files.ACTOR_FILE).stat().st_size < 2_000_000
    assert description["log_bytes"] == (export / export_files.LOG_FILE).stat().st_size
    assert description["run"]["world"] and description["trained"]["episodes"][0] > 0
    log = export_files.read_training_log(export)
    with np.load(tiny_run_dir / "episodes.npz", allow_pickle=False) as run_log:
        mine = run_log["seed"] == 1
        assert (
            set(log) == set(export_files.LOG_COLUMNS)
            and [len(log["seed"])] == description["trained"]["episodes"]
        )
        for column in export_files.LOG_COLUMNS:
            np.testing.assert_array_equal(log[column], run_log[column][mine])


def test_export_of_a_non_default_run_needs_its_command(tiny_run_dir, tmp_path):
    with pytest.raises(
        export_files.ExportError, match=r"not trained on mudpit train's training set.*pass the command"
    ):
        export_policy(tiny_run_dir, [1], tmp_path)
    with pytest.raises(export_files.ExportError, match=r"has seeds \[3, 1\], not 7"):
        export_policy(tiny_run_dir, [1, 7], tmp_path, command=COMMAND)
    with pytest.raises(export_files.ExportError, match=r"distinct seeds"):
        export_policy(tiny_run_dir, [1, 1], tmp_path, command=COMMAND)


def test_a_run_whose_checkpoint_counts_were_edited_is_not_exported(tiny_run_dir, tmp_path, capsys):
    """Issue 36, 2: log_rows edited in a finished run must not export the first rows as the whole log."""
    from mudpit.experiments.store import checkpoint

    run = tmp_path / "run"
    shutil.copytree(tiny_run_dir, run)
    meta = json.loads((run / checkpoint.METADATA).read_text())
    edited = {**meta, "log_rows": meta["log_rows"] // 2}
    argv = ["export", "--run", str(run), "--seeds", "all", "--train-command", COMMAND]
    (run / checkpoint.METADATA).write_text(json.dumps(edited, indent=2))
    assert main([*argv, "--out", str(tmp_path / "a")]) == 2
    assert "was altered after it was written" in capsys.readouterr().err
    checkpoint.write_metadata(run, edited)  # sealed again: the log itself still disagrees
    assert main([*argv, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert f"episode log {run / 'episodes.npz'} does not match its checkpoint" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_damaged_or_foreign_exports_are_refused(export, pits, tmp_path):
    env_params = evaluation.env_params_for(pits, Export.read(export).env_config())

    def altered(name, change):
        bad = tmp_path / name
        shutil.copytree(export, bad)
        change(bad)
        return bad

    truncated = altered("truncated", lambda d: (d / export_files.ACTOR_FILE).write_bytes(b"\x80"))
    with pytest.raises(export_files.ExportError, match=r"exported actor .* truncated or corrupt"):
        Export.read(truncated).load(env_params)
    no_log = altered("no-log", lambda d: (d / export_files.LOG_FILE).unlink())
    with pytest.raises(export_files.ExportError, match=r"exported log .*episodes.npz is missing"):
        Export.read(no_log).load(env_params)  # policy.json vouches for a log: the export is incomplete

    def edit_env(d):  # a slower machine and no terminal reward: every result would change
        payload = json.loads((d / export_files.DESCRIPTION_FILE).read_text())
        payload["run"]["env"] = {**payload["run"]["env"], "v_max_forward_mps": 0.3, "k_term": 0.0}
        (d / export_files.DESCRIPTION_FILE).write_text(json.dumps(payload))

    with pytest.raises(export_files.ExportError, match=r"policy\.json was altered after export"):
        Export.read(altered("env", edit_env)).load(env_params)

    def other_world(d):  # an export of another world, its description hashed as an export's is
        payload = json.loads((d / export_files.DESCRIPTION_FILE).read_text())
        payload["run"]["world"] = {**payload["run"]["world"], "tractive_fraction": 0.31}
        payload[export_files.DESCRIPTION_HASH] = export_files.description_sha256(payload)
        (d / export_files.DESCRIPTION_FILE).write_text(json.dumps(payload))

    with pytest.raises(export_files.ExportError, match="world with other vehicle knobs"):
        Export.read(altered("world", other_world)).load(env_params)
    with pytest.raises(export_files.ExportError, match="not a mudpit exported policy"):
        Export.read(altered("format", lambda d: (d / export_files.DESCRIPTION_FILE).write_text("{}"))).load(
            env_params
        )
    with pytest.raises(export_files.ExportError, match="unreadable"):
        Export.read(tmp_path / "nothing").load(env_params)


def test_the_shipped_policy_is_a_full_budget_tampo_run(capsys):
    description = export_files.read_description(export_files.SHIPPED_POLICY)
    log = export_files.read_training_log(
        export_files.SHIPPED_POLICY
    )  # None for an export that predates carried logs
    assert description["seeds"] == [0]
    assert log is None or [len(log["seed"])] == description["trained"]["episodes"]
    assert (description["algorithm"], description["variant"]) == ("tampo", "full")
    assert description["run"]["episodes"] == 10_000 and description["trained"]["env_steps"] >= 2_560_000
    assert description["trained"]["command"].startswith("mudpit train --algo tampo")
    assert len(description["trained"]["commit"]) >= 7
    assert sum(f.stat().st_size for f in export_files.SHIPPED_POLICY.iterdir()) < 2_000_000


def test_evaluate_without_run_evaluates_the_shipped_policy(tmp_path, capsys):
    """In the default world, and it escapes the easiest pit (dry-ish, shallow, wide) as TAMPO should."""
    pits = tmp_path / "easy.csv"
    pits.write_text("mu_base,b_m,depth,id\n0.70,3.3,0.16,easy\n")
    assert main(["evaluate", "--scenarios", str(pits), "--reps", "0", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["policy"].startswith("tampo/full") and res["run"]["exported"] == str(
        export_files.SHIPPED_POLICY
    )
    assert res["episodes"][0]["success"]


def test_an_export_is_refused_while_a_training_writes_the_run_and_readers_share_the_lock(
    tiny_run_dir, tmp_path
):
    import fcntl
    import os

    from mudpit.experiments.training.train import LOCK_FILE, run_directory_lock, run_reading_lock

    run = tmp_path / "run"
    shutil.copytree(tiny_run_dir, run)
    fd = os.open(run / LOCK_FILE, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a trainer's lock, as run_directory_lock takes it
        os.pwrite(fd, b"4242\n", 0)
        with pytest.raises(ValueError, match=r"a training \(PID 4242\) is writing"):
            export_policy(run, None, tmp_path / "out")
        assert not (tmp_path / "out").exists()
    finally:
        os.close(fd)
    with run_reading_lock(run), run_reading_lock(run):  # two readers at once
        with pytest.raises(ValueError, match="is training in"):
            with run_directory_lock(run):
                pass
