"""A trained policy from disk, one interface for both places it comes from.

* :class:`RunDirectory`: a ``mudpit train`` directory, every seed's mean-action policy, rebuilt from the
  run description its checkpoint carries (its hash checked against the checkpoint identity). A
  checkpoint written before descriptions were stored is read as ``mudpit train`` writes it (default
  config of its algorithm and variant, seeds from its log), and then only the state's structure,
  shapes and dtypes can be checked.
* :class:`Export`: a ``mudpit export`` directory (:mod:`mudpit.experiments.store.export`), the exported
  seeds of a run, which its ``policy.json`` describes, loaded after every check of its files.

Both answer the same questions (the algorithm, the seeds, the MDP to test it in, its weights as a
:class:`TrainedRun`, its training log, what its evaluations depend on), so ``mudpit evaluate`` and the
report evaluate either the same way (:func:`evaluate_trained`). Both refuse a world (the vehicle knobs)
other than the one the policy was trained in.
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from mudpit.agents.registry import make_algorithm, stored_config
from mudpit.env.config import EnvConfig
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.evaluation.evaluate import evaluate, evaluation_config
from mudpit.experiments.evaluation.statistics import BOOTSTRAP_REPS
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.episodes import load_log
from mudpit.experiments.store.export import (
    ACTOR_FILE,
    DESCRIPTION_FILE,
    LOG_COLUMNS,
    LOG_FILE,
    ExportError,
    read_description,
    read_training_log,
    read_verified,
)
from mudpit.experiments.store.files import load_error_text
from mudpit.experiments.store.world import same_world, world_description


@dataclasses.dataclass(frozen=True)
class TrainedRun:
    """A trained policy's deterministic actor and every seed's weights."""

    policy: object  # an ActorPolicy (static, hashable)
    params: object  # the actor's params, leaves (seeds, ...)
    seeds: list[int]
    meta: dict  # checkpoint.json, or the export's algorithm, variant, package version and run description
    description_stored: bool  # False: an older checkpoint, read as `mudpit train` writes it


class _Described:
    """What both kinds of directory name in their description (``meta``): the algorithm and variant."""

    meta: dict

    @property
    def algorithm(self) -> str:
        return str(self.meta.get("algorithm"))

    @property
    def variant(self) -> str:
        return str(self.meta.get("variant", "full"))


@dataclasses.dataclass(frozen=True)
class RunDirectory(_Described):
    """A ``mudpit train`` directory, as its checkpoint describes it."""

    path: Path
    meta: dict  # checkpoint.json
    given: str  # the path as it was named, as the evaluation result records it

    @classmethod
    def read(cls, path) -> RunDirectory:
        given, path = str(path), Path(path)
        if not checkpoint.exists(path):
            raise ValueError(f"{given} holds no {checkpoint.METADATA}: not a `mudpit train` run directory")
        return cls(path, checkpoint.read_metadata(path), given)

    @property
    def label(self) -> str:
        return f"{self.meta['algorithm']}/{self.meta['variant']}"

    @property
    def n_seeds(self) -> int:
        return len(self.meta.get("episodes_per_seed", []))

    @property
    def env_steps(self) -> int:
        return int(self.meta.get("env_steps_per_seed", 0))

    @property
    def episodes(self) -> int:
        return int(sum(self.meta.get("episodes_per_seed", [])))

    def env_config(self) -> EnvConfig:
        """The MDP the run was trained on, without heading noise (``EnvConfig()`` for old runs)."""
        description = self.meta.get("run") or {}
        return evaluation_config(EnvConfig.from_dict(description.get("env", {})))

    def load(self, env_params) -> TrainedRun:
        """The mean-action policy of every seed. ``env_params`` shapes the template only: the state's
        leaves do not depend on the scenario bank."""
        run_dir, meta = self.path, self.meta
        description = meta.get("run")
        if description is not None:
            if checkpoint.config_hash(description) != meta.get("config_hash"):
                raise checkpoint.CheckpointError(
                    f"{run_dir / checkpoint.METADATA}: its run description does not match its config hash "
                    "(edited by hand?); train the run again"
                )
            seeds, config = list(description["seeds"]), description["config"]
            world, here = description.get("world"), world_description(env_params.tuning)
            if world is not None and not same_world(world, here):
                raise checkpoint.CheckpointError(
                    f"{run_dir} was trained in a world with other vehicle knobs or physics ({world}) than "
                    f"the one it would be evaluated in ({here}); evaluate it with the vehicle it was trained "
                    "with, or train it again"
                )
        else:
            seeds, config = _seeds_from_log(run_dir, len(meta.get("episodes_per_seed", []))), {}
        env = MudPitEnv(config=env_params.config)
        name = str(meta.get("algorithm"))
        algo = make_algorithm(name, env, str(meta.get("variant", "full")), **stored_config(name, config))
        shapes = jax.eval_shape(algo.init, jax.random.PRNGKey(0), env_params)
        devices = int(meta.get("devices", 1))  # a run split over devices saved (devices, seeds/device, ...)
        lead = (devices, len(seeds) // devices) if devices > 1 else (len(seeds),)
        template = jax.tree.map(lambda s: np.zeros((*lead, *s.shape), s.dtype), shapes)
        identity = checkpoint.Identity(
            algorithm=algo.name,
            variant=str(meta.get("variant")),
            config_hash=str(meta.get("config_hash")),
            package_version=meta.get("package_version"),
        )
        state, _ = checkpoint.load(run_dir, template, identity)
        policy_params = algo.policy_params(state)
        params = jax.tree.map(lambda x: x.reshape((len(seeds), *x.shape[len(lead) :])), policy_params)
        return TrainedRun(algo.policy, params, seeds, meta, description is not None)

    def record(self, run: TrainedRun) -> dict:
        """What was evaluated, as the result's ``run`` says it."""
        keys = (
            "algorithm",
            "variant",
            "config_hash",
            "iterations",
            "env_steps_per_seed",
            "episodes_per_seed",
        )
        return {
            "dir": self.given,
            **{k: run.meta.get(k) for k in keys},
            "description": "stored" if run.description_stored else "assumed: mudpit train defaults",
        }

    def provenance(self, result: dict) -> str:
        """Where the policy came from, in a few words (the report's Table 6)."""
        return result["run"]["description"]

    def training_log(self) -> dict[str, np.ndarray]:
        """The per-episode log columns of :data:`~mudpit.experiments.store.export.LOG_COLUMNS`: the rows
        its checkpoint counts, after the log's counts are checked against it (``load_log``)."""

        path = self.path / "episodes.npz"
        columns = load_log(path, self.meta).columns()
        missing = [k for k in LOG_COLUMNS if k not in columns]
        if missing and columns:
            raise ValueError(f"its episode log {path} lacks the column(s) {missing}; train it again")
        return {k: columns.get(k, np.zeros(0)) for k in LOG_COLUMNS}

    def identity(self) -> dict:
        """What its evaluations depend on: the checkpoint's identity and progress (its state's SHA-256)."""
        progress = ("config_hash", "package_version", "iterations", "env_steps_per_seed", "state_sha256")
        return {"checkpoint": {k: self.meta.get(k) for k in progress}}


@dataclasses.dataclass(frozen=True)
class Export(_Described):
    """A ``mudpit export`` directory: the exported seeds, as its checked ``policy.json`` describes them."""

    path: Path
    meta: dict  # policy.json

    @classmethod
    def read(cls, path) -> Export:
        return cls(Path(path), read_description(path))

    @property
    def label(self) -> str:
        return f"{self.meta['algorithm']}/{self.meta['variant']} (exported {_seeds_text(self.meta['seeds'])})"

    @property
    def n_seeds(self) -> int:
        return len(self.meta["seeds"])

    @property
    def env_steps(self) -> int:
        return int(self.meta["trained"]["env_steps"])

    @property
    def episodes(self) -> int:
        return int(sum(self.meta["trained"]["episodes"]))

    def env_config(self) -> EnvConfig:
        """The MDP the exported policy was trained on, without heading noise (a test's)."""
        return evaluation_config(EnvConfig.from_dict(self.meta["run"]["env"]))

    def load(self, env_params) -> TrainedRun:
        """The exported seeds' policy as a :class:`TrainedRun`, after every check: format, the actor
        file's size and hash, its arrays against the actor's (a leading axis of one row per seed; none
        in a format-1 export of one seed), and the world."""
        path = self.path
        payload = read_description(path)
        description = payload["run"]
        here = world_description(env_params.tuning)
        if not same_world(description["world"], here):
            raise ExportError(
                f"the policy in {path} was trained in a world with other vehicle knobs or physics "
                f"({description['world']}) than this one ({here}); evaluate it with the vehicle it was "
                "trained with, or train and export a policy for this world"
            )
        data = read_verified(path, payload, ACTOR_FILE, "actor")
        if "log_sha256" in payload:
            read_verified(path, payload, LOG_FILE, "log")  # the whole export is vouched for, or refused
        env = MudPitEnv(config=env_params.config)
        config = stored_config(payload["algorithm"], description["config"])
        algo = make_algorithm(payload["algorithm"], env, payload["variant"], **config)
        obs = jnp.zeros(env.observation_space(env_params).shape, jnp.float32)
        template = jax.eval_shape(algo.actor.init, jax.random.PRNGKey(0), obs)
        seeds = list(payload["seeds"])
        if payload["format"] != 1:
            template = jax.tree.map(lambda x: jax.ShapeDtypeStruct((len(seeds), *x.shape), x.dtype), template)
        try:
            stored = serialization.msgpack_restore(data)
            params = serialization.from_state_dict(template, stored)
        except Exception as err:  # msgpack and flax raise several types for damaged or foreign input
            raise ExportError(f"{path / ACTOR_FILE} does not hold this actor's params ({err})") from None
        for ref, leaf in zip(jax.tree.leaves(template), jax.tree.leaves(params), strict=True):
            if np.shape(leaf) != ref.shape or np.asarray(leaf).dtype != ref.dtype:
                raise ExportError(
                    f"{path / ACTOR_FILE}: an array is {np.asarray(leaf).dtype}{list(np.shape(leaf))}, the "
                    f"actor expects {ref.dtype}{list(ref.shape)}"
                )
        batched = jax.tree.map(
            lambda x: jnp.asarray(x)[None] if payload["format"] == 1 else jnp.asarray(x), params
        )
        meta = {k: payload[k] for k in ("algorithm", "variant", "package_version")}
        return TrainedRun(algo.policy, batched, seeds, {**meta, "run": description}, True)

    def record(self, run: TrainedRun) -> dict:
        """What was evaluated, as the result's ``run`` says it."""
        return {
            "exported": str(self.path),
            **{k: self.meta[k] for k in ("algorithm", "variant", "seeds", "trained")},
        }

    def provenance(self, result: dict) -> str:
        trained = self.meta["trained"]
        return (
            f"export of {_seeds_text(self.meta['seeds'])} of `{trained['command']}` "
            f"(commit {trained['commit'][:12]})"
        )

    def training_log(self) -> dict[str, np.ndarray] | None:
        """The exported seeds' log, None for an export written before exports carried one."""
        return read_training_log(self.path)

    def identity(self) -> dict:
        """What its evaluations depend on: the actor's SHA-256 and the hash of the description of the run
        it came from (its config, MDP and world)."""
        keys = ("algorithm", "variant", "seeds", "package_version", "actor_sha256")
        export = {k: self.meta.get(k) for k in keys}
        return {"export": {**export, "run_hash": checkpoint.config_hash(self.meta["run"])}}


def _seeds_text(seeds) -> str:
    return f"seed{'s' * (len(seeds) > 1)} {', '.join(map(str, seeds))}"


def read_trained(path) -> RunDirectory | Export | None:
    """The trained policy in directory ``path`` (a checkpoint wins over an export beside it), None if
    it holds neither."""
    if checkpoint.exists(path):
        return RunDirectory.read(path)
    if (Path(path) / DESCRIPTION_FILE).is_file():
        return Export.read(path)
    return None


def evaluate_trained(env_params, trained: RunDirectory | Export, reps: int = BOOTSTRAP_REPS) -> dict:
    """Every seed of the trained policy on the pits of ``env_params``, which should be built under its
    own MDP (``env_params_for(scenarios, trained.env_config())``): the result dict of
    :func:`~mudpit.experiments.evaluation.evaluate.evaluate`, with ``run`` saying what was evaluated."""
    run = trained.load(env_params)
    res = evaluate(env_params, run.policy, run.params, run.seeds, label=trained.label, reps=reps)
    res["run"] = trained.record(run)
    return res


def _seeds_from_log(run_dir: Path, n_seeds: int) -> list[int]:
    try:
        with np.load(run_dir / "episodes.npz", allow_pickle=False) as log:
            column = log["seed"]
    # a damaged zip raises BadZipFile, a damaged member ValueError, EOFError or OSError
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as err:
        raise checkpoint.CheckpointError(
            f"episode log of {run_dir} is unreadable ({load_error_text(err)})"
        ) from None
    seeds = list(dict.fromkeys(int(s) for s in column))  # the order `mudpit train --seeds` gave
    if len(seeds) != n_seeds:
        raise checkpoint.CheckpointError(
            f"{run_dir}: its checkpoint predates stored run descriptions and its log names the seeds "
            f"{seeds} of its finished episodes, not all {n_seeds}: its seeds are unknown; train it again"
        )
    return seeds
