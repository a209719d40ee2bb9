"""Training runs end to end on a tiny budget: the log, resume after a stop, refusal of bad checkpoints,
one trainer per directory, --set overrides, TensorBoard curves."""

import dataclasses
import hashlib
import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from flax import serialization

from mudpit.agents.registry import make_algorithm
from mudpit.cli import main
from mudpit.env.config import EnvConfig
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.episodes import load_log
from mudpit.experiments.training.budget import parse_seeds, plan, step_budget
from mudpit.experiments.training.overrides import parse_overrides
from mudpit.experiments.training.progress import TENSORBOARD_DIR
from mudpit.experiments.training.train import run_description, run_directory_lock, train
from tests.experiments.tinyrun import RUN_CHUNK as CHUNK
from tests.experiments.tinyrun import RUN_EPISODES as EPISODES
from tests.experiments.tinyrun import RUN_T_MAX as T_MAX
from tests.experiments.tinyrun import SMALL, TRAIN_SCENARIOS

#: tinyrun.py's MDP and config: episodes of T_max = 16 steps, so that a tiny budget ends many: 32 episodes
#: x 16 = 512 steps per seed; 8 envs x 16 steps = 128 steps per iteration -> 4 iterations in 2 chunks, 64
#: steps per env. These runs use seeds 0 and 1.


@pytest.fixture(scope="module")
def env():
    return MudPitEnv(scenario_ids=TRAIN_SCENARIOS, config=EnvConfig(t_max=T_MAX))


@pytest.fixture(scope="module")
def env_params(env):
    return env.default_params


@pytest.fixture(scope="module")
def algo(env):
    return make_algorithm("tampo", env, **SMALL)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory, algo, env_params):
    out = tmp_path_factory.mktemp("full")
    result = train(algo, env_params, (0, 1), EPISODES, out, chunk_iterations=CHUNK, show_progress=False)
    return out, result


@pytest.fixture(scope="module")
def resumed_run(tmp_path_factory, algo, env_params):
    out = tmp_path_factory.mktemp("resumed")
    first = train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False, stop_after_chunks=1)
    second = train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)
    return out, first, second


def test_budget_is_episodes_times_t_max(full_run, env_params):
    _, result = full_run
    assert step_budget(EPISODES, T_MAX) == 512
    assert result.env_steps_per_seed == 512
    assert result.plan.iterations == 4


def test_log_holds_every_finished_episode(full_run):
    out, result = full_run
    with np.load(out / "episodes.npz") as f:
        cols = {k: f[k] for k in f.files}
    assert set(cols) >= {"seed", "episode", "episode_return", "length", "success", "escape_time_s", "r_tae"}
    assert {"alpha", "actor_loss", "critic_loss"} <= set(cols)
    assert [int(np.sum(cols["seed"] == s)) for s in (0, 1)] == result.episodes_per_seed
    # 64 steps per env: every env ends at least 64 / T_max episodes (more if some end early)
    assert min(result.episodes_per_seed) >= 8 * 64 // T_MAX
    assert np.all(cols["length"] >= 1) and np.all(cols["length"] <= T_MAX)
    assert np.all(np.isnan(cols["escape_time_s"]) == ~cols["success"])
    for s in (0, 1):
        np.testing.assert_array_equal(
            cols["episode"][cols["seed"] == s], np.arange(result.episodes_per_seed[s])
        )


def test_resume_ends_with_the_same_episodes_and_a_finite_state(full_run, resumed_run, algo, env_params):
    full_out, full = full_run
    out, first, second = resumed_run
    assert first.env_steps_per_seed == 256 and second.resumed_from_iteration == 2
    assert second.env_steps_per_seed == 512
    assert second.episodes_per_seed == full.episodes_per_seed
    with np.load(full_out / "episodes.npz") as a, np.load(out / "episodes.npz") as b:
        np.testing.assert_array_equal(a["episode_return"], b["episode_return"])
    template = jax.tree.map(lambda x: np.stack([x, x]), algo.init(jax.random.PRNGKey(0), env_params))
    identity_meta = json.loads((out / checkpoint.METADATA).read_text())
    state, _ = checkpoint.load(out, template, checkpoint.Identity(**{k: identity_meta[k] for k in (
        "algorithm", "variant", "config_hash", "package_version")}))  # fmt: skip
    # networks, optimiser moments, TAMPO's context; the env state is left out: its adhesion ring buffer
    # marks unseen slots with -inf on purpose
    learner = (state.actor_params, state.critic_params, state.target_critic_params, state.actor_opt,
               state.critic_opt, state.eta, state.sigma_v_max, state.loop.obs)  # fmt: skip
    for leaf in jax.tree.leaves(learner):
        if np.issubdtype(np.asarray(leaf).dtype, np.floating):
            assert np.all(np.isfinite(leaf))
    assert len(list(out.glob("state-*.msgpack"))) == 1  # older states are removed
    # the checkpoint's training time is both sittings', the second adding its own to the first's
    assert 0.0 < first.total_wall_s < second.total_wall_s
    assert identity_meta["total_wall_s"] == round(second.total_wall_s, 1)


def test_truncated_checkpoint_is_refused(full_run, tmp_path, algo, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    state_file = next(out.glob("state-*.msgpack"))
    state_file.write_bytes(state_file.read_bytes()[:1000])
    with pytest.raises(checkpoint.CheckpointError, match="truncated or corrupt"):
        train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def test_corrupt_metadata_is_refused(full_run, tmp_path, algo, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    (out / checkpoint.METADATA).write_text("{ not json")
    with pytest.raises(checkpoint.CheckpointError, match="unreadable"):
        train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def test_a_resume_with_another_set_value_is_refused_naming_the_field(full_run, tmp_path, env, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    overrides, _ = parse_overrides(["critic_lambda=0"], "tampo")
    other = make_algorithm("tampo", env, **{**SMALL, **overrides})
    with pytest.raises(checkpoint.CheckpointError, match=r"config\.critic_lambda 0\.95 there, 0\.0 here"):
        train(other, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)
    ppo = make_algorithm("ppo", env, num_envs=8, rollout_steps=16, minibatch_size=64)
    with pytest.raises(checkpoint.CheckpointError, match="algorithm 'tampo'"):
        train(ppo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def test_bad_inputs_are_refused(env):
    with pytest.raises(ValueError, match="valid algorithms"):
        make_algorithm("a3c", env)
    with pytest.raises(ValueError, match="TAMPO ablation"):
        make_algorithm("ppo", env, variant="no-terrain")
    with pytest.raises(ValueError, match="valid keys"):
        make_algorithm("tampo", env, num_env=3)
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4) and parse_seeds("1,5") == (1, 5)
    for bad in ("a-b", "3,3", ""):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)
    assert parse_seeds("2147483647") == (2**31 - 1,)  # the largest seed every store holds
    for wide in ("2147483648", "0-99999999999", "1,4294967296"):  # refused before a range is built
        with pytest.raises(ValueError, match=r"--seeds must lie in \[0, 2\^31 - 1"):
            parse_seeds(wide)


def test_a_world_description_that_predates_a_knob_counts_it_at_its_neutral_value():
    from mudpit.experiments.store.world import same_world

    here = {"physics": 2, "tractive_fraction": 0.45, "bottom_moduli_ratio": 1.0, "unload_modulus_au": 135.0e6}
    assert same_world({"physics": 2, "tractive_fraction": 0.45}, here)  # both knobs at their neutral values
    assert not same_world({"physics": 2, "tractive_fraction": 0.45}, {**here, "unload_modulus_au": 200.0e6})
    assert same_world(here, here)
    assert not same_world({"physics": 2, "tractive_fraction": 0.45}, {**here, "bottom_moduli_ratio": 0.8})
    assert not same_world({"physics": 2, "tractive_fraction": 0.40}, here)


def test_a_world_of_other_physics_is_another_world():
    """A description that names no physics version was recorded under the soil before it became state
    (version 1): the same knobs in today's world are another world, and so is any other version."""
    from mudpit.experiments.store.world import default_world, same_world
    from mudpit.vehicle.model import PHYSICS_VERSION

    here = default_world()
    assert here["physics"] == PHYSICS_VERSION == 2
    knobs_only = {k: v for k, v in here.items() if k != "physics"}
    assert not same_world(knobs_only, here)
    assert not same_world({**here, "physics": 1}, here)
    assert same_world(dict(here), here)


def test_set_values_take_the_declared_types_and_shape_the_run_identity(algo, env_params):
    algo_overrides, env_overrides = parse_overrides(
        ["actor_lr=1e-4", "epochs=3", "normalize_advantages=true", "clip_eps=None", "timeout=truncate"],
        "tampo",
    )
    assert algo_overrides == {"actor_lr": 1e-4, "epochs": 3, "normalize_advantages": True, "clip_eps": None}
    assert env_overrides == {"timeout": "truncate"}
    assert parse_overrides(["env.k_t=0.5"], "ppo") == ({}, {"k_t": 0.5})
    for bad, why in (
        ("num_env=3", "valid keys are the fields of TAMPOConfig: gamma, .*; EnvConfig: dt, t_max"),
        ("epochs=2.5", "TAMPOConfig.epochs takes an integer"),
        ("actor_lr=nan", "takes a finite number"),
        ("normalize_advantages=maybe", "takes true or false"),
        ("actor_lr", "KEY=VALUE"),
        ("agent.gamma=0.9", "prefix must be one of algo, env"),
    ):
        with pytest.raises(ValueError, match=why):
            parse_overrides([bad], "tampo")
    with pytest.raises(ValueError, match="given twice"):
        parse_overrides(["gamma=0.9", "algo.gamma=0.8"], "tampo")
    with pytest.raises(ValueError, match=r"EnvConfig\.k_t must be in \(0\.0, 1\.0\)"):
        EnvConfig(**parse_overrides(["k_t=2"], "tampo")[1])  # the dataclass's own range check
    # the overrides are part of the run's identity, and so is every pit's parameters (a CSV with the
    # same ids but other pits is another run)
    run = plan(algo, env_params, (0, 1), EPISODES, CHUNK, "full")
    base = run_description(algo, run, env_params)
    # a shaped task reward must shape at the learner's discount (Ng et al.'s invariance)
    shaped = dataclasses.replace(env_params.config, reward="task-climb", shaping_gamma=0.95)
    with pytest.raises(
        ValueError, match=r"shaping_gamma = 0\.95 but the learner discounts with gamma = 0\.99"
    ):
        plan(algo, dataclasses.replace(env_params, config=shaped), (0, 1), EPISODES, CHUNK, "full")
    changed = make_algorithm("tampo", algo.env, **SMALL, **algo_overrides)
    description = run_description(changed, run, env_params)
    assert description["overrides"] == {**SMALL, **algo_overrides, "t_max": T_MAX}
    assert checkpoint.config_hash(description) != checkpoint.config_hash(base)
    pit = base["scenarios"][0]
    assert set(pit) == {"id", "mu_base", "b_m", "a_m", "depth", "noise_seed"}
    other_pits = {**base, "scenarios": [{**pit, "mu_base": 0.5}, *base["scenarios"][1:]]}
    assert (
        checkpoint.differing_fields(base, other_pits) == f"scenarios[{pit['id']}].mu_base 0.7 there, 0.5 here"
    )


def test_a_second_trainer_on_a_locked_directory_is_refused_until_the_first_dies(tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", LOCK_HOLDER, str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "locked\n"
        # refused before the scenario bank is built: no "building ..." line
        assert main(["train", "--algo", "tampo", "--episodes", "1", "--out", str(out)]) == 2
        captured = capsys.readouterr()
        assert f"another process (PID {holder.pid}) is training in {out}" in captured.err
        assert "building" not in captured.out
    finally:
        holder.kill()  # SIGKILL: no clean-up runs, the kernel drops the lock
        holder.wait()
    with run_directory_lock(out):
        assert (out / ".lock").read_text() == f"{os.getpid()}\n"


#: A process that holds a run directory's lock until its stdin closes.
LOCK_HOLDER = """import sys
from mudpit.experiments.training.train import run_directory_lock
with run_directory_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--out", "{file}"], "is an existing file, not a directory"),
        (["--out", "{dir}", "--episodes", "0"], "--episodes must be >= 1"),
        (["--out", "{dir}", "--set", "learning_rate=1e-4"], "unknown --set key 'learning_rate'"),
        # the episode log's int32 seed column would wrap it (issue 36, 1)
        (["--out", "{dir}", "--seeds", "99999999999"], "--seeds must lie in [0, 2^31 - 1"),
    ],
)
def test_train_refuses_bad_input_before_building_the_scenario_bank(tmp_path, capsys, argv, message):
    (tmp_path / "file").write_text("not a directory")
    argv = [a.format(file=tmp_path / "file", dir=tmp_path / "run") for a in argv]
    assert main(["train", "--algo", "tampo", *argv]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and "building" not in captured.out


def test_checkpoint_arrays_are_keyed_by_their_tree_path(tmp_path):
    """Two leaves of one shape cannot trade places unnoticed: each is stored under its path, and a
    state whose paths differ from the template's is refused naming the first."""
    state = {
        "actor": {"kernel": np.ones((3, 3), np.float32)},
        "critic": {"kernel": np.zeros((3, 3), np.float32)},
    }
    identity = checkpoint.Identity("tampo", "full", "hash", "0.2.0")
    checkpoint.save(tmp_path, state, identity, {"iterations": 1})
    meta = checkpoint.read_metadata(tmp_path)
    stored = serialization.msgpack_restore((tmp_path / meta["state_file"]).read_bytes())
    assert sorted(stored) == ["['actor']['kernel']", "['critic']['kernel']"]
    loaded, _ = checkpoint.load(tmp_path, state, identity)
    np.testing.assert_array_equal(loaded["actor"]["kernel"], 1.0)
    np.testing.assert_array_equal(loaded["critic"]["kernel"], 0.0)
    renamed = {"actor": state["actor"], "value": state["critic"]}
    with pytest.raises(checkpoint.CheckpointError, match=r"no array at \['value'\]\['kernel'\]"):
        checkpoint.load(tmp_path, renamed, identity)
    # mudpit 0.1's format keyed the arrays by index; its runs are still read, in leaf order
    old = serialization.msgpack_serialize({"0": state["actor"]["kernel"], "1": state["critic"]["kernel"]})
    (tmp_path / meta["state_file"]).write_bytes(old)
    meta.update(format=1, state_bytes=len(old), state_sha256=hashlib.sha256(old).hexdigest())
    (tmp_path / checkpoint.METADATA).write_text(json.dumps(meta))
    loaded, _ = checkpoint.load(tmp_path, state, identity)
    np.testing.assert_array_equal(loaded["critic"]["kernel"], 0.0)


def test_a_truncated_episode_log_is_refused_naming_the_file(full_run, tmp_path, algo, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    log = out / "episodes.npz"
    log.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    with pytest.raises(checkpoint.CheckpointError, match=f"episode log {log} is truncated or corrupt"):
        train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def _scalar_events(run_dir, seed) -> dict[str, list[tuple[int, float]]]:
    """{tag: [(step, value), ...]} of every event file of a seed (TFRecord framing: length, its CRC,
    the Event proto, its CRC)."""
    from tensorboardX.proto.event_pb2 import Event

    scalars: dict[str, list] = {}
    for path in sorted((run_dir / TENSORBOARD_DIR / f"seed-{seed}").glob("events.out.tfevents.*")):
        data, at = path.read_bytes(), 0
        while at < len(data):
            (length,) = struct.unpack_from("<Q", data, at)
            event = Event.FromString(data[at + 12 : at + 12 + length])
            at += 12 + length + 4
            for value in event.summary.value:
                scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
    return scalars


def test_tensorboard_curves_are_written_per_seed_against_env_steps_without_duplicates(full_run, resumed_run):
    pytest.importorskip("tensorboardX")
    iteration_steps = [128, 256, 384, 512]  # 4 iterations of 128 env steps per seed
    for seed in (0, 1):
        full = _scalar_events(full_run[0], seed)
        assert {"episode/return", "episode/success_rate", "episode/r_tae", "train/critic_loss"} <= set(full)
        assert [step for step, _ in full["train/critic_loss"]] == iteration_steps
        # the resumed run wrote each chunk once: its two sittings' files hold every step once
        resumed = _scalar_events(resumed_run[0], seed)
        assert [step for step, _ in resumed["train/critic_loss"]] == iteration_steps
        assert [s for s, _ in resumed["episode/return"]] == [s for s, _ in full["episode/return"]]


def test_without_tensorboardx_training_goes_on_and_says_once_how_to_get_curves(
    tmp_path, monkeypatch, capsys, algo, env_params
):
    from mudpit.experiments.training import progress

    monkeypatch.setitem(sys.modules, "tensorboardX", None)  # import tensorboardX raises ImportError
    monkeypatch.setattr(progress, "_TENSORBOARD_NOTE_SHOWN", False)
    for name in ("a", "b"):
        train(
            algo,
            env_params,
            (0, 1),
            EPISODES,
            tmp_path / name,
            CHUNK,
            show_progress=False,
            stop_after_chunks=1,
        )
    assert capsys.readouterr().out.count("pip install 'mudpit[tensorboard]'") == 1
    assert checkpoint.exists(tmp_path / "a") and not (tmp_path / "a" / TENSORBOARD_DIR).exists()


def test_the_log_counts_of_a_checkpoint_are_cross_checked_against_the_log(tmp_path):
    """log_rows and episodes_per_seed must be the log's own counts of the iterations done; the rows of a
    chunk a kill left beyond the checkpoint (iteration >= iterations) are dropped, not counted."""
    path = tmp_path / "episodes.npz"
    seed = np.array([0, 1, 0, 1, 1, 0, 0])
    iteration = np.array([0, 0, 1, 1, 1, 2, 2])  # the last two: a chunk redone on resume
    np.savez(path, seed=seed, iteration=iteration, success=np.zeros(7, bool))
    meta = {"iterations": 2, "log_rows": 5, "episodes_per_seed": [2, 3], "run": {"seeds": [0, 1]}}
    assert len(load_log(path, meta)) == 5
    for edit in ({"log_rows": 3}, {"episodes_per_seed": [3, 2]}, {"iterations": 3}, {"log_rows": 7}):
        with pytest.raises(checkpoint.CheckpointError, match=f"episode log {path} does not match"):
            load_log(path, {**meta, **edit})
    with pytest.raises(checkpoint.CheckpointError, match="holds fewer than the checkpoint's 9 rows"):
        load_log(path, {**meta, "log_rows": 9})


def test_a_disk_too_full_for_the_next_checkpoint_is_found_before_the_chunk(
    tmp_path, monkeypatch, algo, env_params
):
    """Issue 36, 7: a training found a full disk only after its chunk had run."""
    from collections import namedtuple

    import mudpit.experiments.training.train as training

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr("shutil.disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    ran = []

    class Programs(training._Programs):
        def chunk(self, *args):
            ran.append(1)
            return super().chunk(*args)

    monkeypatch.setattr(training, "_programs", lambda algo, n: Programs(algo, n))
    with pytest.raises(
        ValueError, match=rf"the disk of {tmp_path / 'run'} is full: the next checkpoint needs"
    ):
        train(algo, env_params, (0, 1), EPISODES, tmp_path / "run", CHUNK, show_progress=False)
    assert not ran and not checkpoint.exists(tmp_path / "run")


def test_seeds_split_over_two_devices_train_as_on_one(tiny_run_dir, tmp_path):
    """``mudpit`` shows each CPU core as a device, and a training then splits its seeds over them with
    ``pmap`` (the path a user's ``mudpit train`` takes on a multi-core machine; this suite's processes
    see one device, tests/conftest.py): tinyrun.py's run trained on two devices logs the episodes the
    one-device run logs, to float32 tolerance."""
    out = tmp_path / "split"
    code = (
        "import sys, jax\n"
        "from tests.experiments.tinyrun import train_tiny_run\n"
        "assert jax.local_device_count() == 2\n"
        "train_tiny_run(sys.argv[1])\n"
    )
    flags = os.environ["XLA_FLAGS"].replace(
        "--xla_force_host_platform_device_count=1", "--xla_force_host_platform_device_count=2"
    )
    root = Path(__file__).resolve().parents[3]
    env = dict(os.environ, XLA_FLAGS=flags, PYTHONPATH=f"{root / 'src'}{os.pathsep}{root}")
    done = subprocess.run(
        [sys.executable, "-c", code, str(out)], capture_output=True, text=True, env=env, timeout=900
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert checkpoint.read_metadata(out)["devices"] == 2
    one, split = (
        load_log(d / "episodes.npz", checkpoint.read_metadata(d)).columns() for d in (tiny_run_dir, out)
    )
    assert len(one["seed"]) == len(split["seed"]) > 0
    for column in ("seed", "episode", "length", "success"):
        np.testing.assert_array_equal(split[column], one[column], err_msg=column)
    np.testing.assert_allclose(split["episode_return"], one["episode_return"], rtol=1e-4, atol=1e-4)
