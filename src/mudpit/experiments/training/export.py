"""``mudpit export --run runs/NAME [--seeds 0-4 | all] --out DIR``: seeds of a trained run as an export.

The files and their checks are :mod:`mudpit.experiments.store.export`'s.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import shlex
from pathlib import Path

import jax
import numpy as np
from flax import serialization

from mudpit.experiments.evaluation.evaluate import env_params_for
from mudpit.experiments.evaluation.trained import Export, RunDirectory, read_trained
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.episodes import load_log
from mudpit.experiments.store.export import (
    ACTOR_FILE,
    DESCRIPTION_FILE,
    DESCRIPTION_HASH,
    EXPORT_FORMAT,
    LOG_COLUMNS,
    LOG_FILE,
    ExportError,
    description_sha256,
)
from mudpit.experiments.store.files import atomic_write_bytes, atomic_write_text
from mudpit.experiments.store.world import default_world, same_world
from mudpit.experiments.training.overrides import config_overrides
from mudpit.experiments.training.train import run_reading_lock, scenario_records
from mudpit.terrain.scenarios import scenario_set


def export_policy(parts, seeds, out, *, command: str | None = None, commit: str | None = None) -> Path:
    """Write the seeds ``seeds`` (a sequence, in the order given, or None for every seed in the parts'
    own order) of one training as an export in ``out``.

    ``parts`` is the ``mudpit train`` run directory, or several directories that are one training split
    by seed: run directories, or exports of them (a part exported as it finished, so that it outlives
    its checkpoint), whose run descriptions agree in everything but their (disjoint) seeds, trained by
    one package version at the same commit(s). A seed's training depends on its own seed alone (its key
    is ``PRNGKey(seed)``), so seeds trained in two processes, as a sitting's time allows, are the seeds
    of one training; their export lists the seeds in the order of ``parts``, and the command is each
    part's, joined by ``&&``.

    ``command`` defaults to the ``mudpit train`` command(s) that make the run (its ``--set`` overrides
    included), which exist only for a run on the training set in the default world (checked: otherwise
    pass it). ``commit`` defaults to the git commit(s) the run's checkpoint records it was trained at,
    else (a checkpoint that predates the record) that of the source tree this package runs from."""
    dirs = [Path(parts)] if isinstance(parts, str | Path) else [Path(d) for d in parts]
    with contextlib.ExitStack() as locks:
        for d in dirs:
            locks.enter_context(run_reading_lock(d))  # no training writes a part while it is read
        return _export(dirs, seeds, out, command, commit)


def _export(dirs: list[Path], seeds, out, command: str | None, commit: str | None) -> Path:
    read = [_Part.read(d, given_command=command) for d in dirs]
    _check_one_training(read)
    held = [s for part in read for s in part.seeds]
    seeds = held if seeds is None else [int(s) for s in seeds]
    missing = [s for s in seeds if s not in held]
    if missing or not seeds or len(set(seeds)) != len(seeds):
        shown = ", ".join(map(str, missing)) if missing else f"{seeds} (distinct seeds, at least one)"
        where = " + ".join(map(str, dirs))
        raise ExportError(f"{where} has seeds {held}, not {shown}")
    used = [part for part in read if set(part.seeds) & set(seeds)]
    order = [s for part in used for s in part.seeds if s in seeds]
    rows = np.array([order.index(s) for s in seeds])
    actor = jax.tree.map(
        lambda *leaves: np.concatenate(leaves)[rows], *(part.actor_rows(seeds) for part in used)
    )
    data = serialization.msgpack_serialize(serialization.to_state_dict(actor))
    logs = [part.log_rows(seeds) for part in used]
    episodes = {s: n for part in used for s, n in part.episodes.items()}
    log = _npz_bytes({c: np.concatenate([part_log[c] for part_log in logs]) for c in LOG_COLUMNS})
    first = read[0]
    payload = {
        "format": EXPORT_FORMAT,
        "algorithm": first.algorithm,
        "variant": first.variant,
        "seeds": seeds,
        "package_version": first.package_version,
        "trained": {
            "command": command or " && ".join(part.command for part in used),
            "commit": commit or first.commit,
            "episodes": [episodes[s] for s in seeds],
            "env_steps": first.env_steps,
        },
        "run": {**first.description, "seeds": held},
        "actor_bytes": len(data),
        "actor_sha256": hashlib.sha256(data).hexdigest(),
        "log_bytes": len(log),
        "log_sha256": hashlib.sha256(log).hexdigest(),
    }
    payload[DESCRIPTION_HASH] = description_sha256(payload)
    out = Path(out)
    atomic_write_bytes(out / ACTOR_FILE, data)
    atomic_write_bytes(out / LOG_FILE, log)
    atomic_write_text(out / DESCRIPTION_FILE, json.dumps(payload, indent=1))  # last: it vouches for both
    return out


@dataclasses.dataclass(frozen=True)
class _Part:
    """One part of a training: a run directory or an export, the seeds it holds and what it says of
    them."""

    path: Path
    trained: RunDirectory | Export
    seeds: list[int]
    description: dict  # the run's
    episodes: dict[int, int]  # per seed
    command: str
    commit: str
    env_steps: int  # per seed, the budget
    iterations: int | None  # done, for a run directory (an export does not record it)

    @classmethod
    def read(cls, path: Path, given_command: str | None) -> _Part:
        trained = read_trained(path)
        if trained is None:
            raise ExportError(
                f"{path} holds neither a {checkpoint.METADATA} nor an export's {DESCRIPTION_FILE}: not a "
                "`mudpit train` run directory or a `mudpit export`"
            )
        meta = trained.meta
        if meta.get("run") is None:
            raise ExportError(f"{path}: its checkpoint predates stored run descriptions; train it again")
        if isinstance(trained, Export):
            done = meta["trained"]
            seeds, counts, iterations = list(meta["seeds"]), done["episodes"], None
            command, commit, env_steps = done["command"], done["commit"], done["env_steps"]
        else:
            seeds, counts, iterations = (
                list(meta["run"]["seeds"]),
                meta["episodes_per_seed"],
                meta["iterations"],
            )
            _run_log(path, meta)  # its counts against the log, before the minute the actor takes to load
            command = given_command or _train_command(path, meta)
            commit = ", ".join(meta.get("source_commits", [])) or checkpoint.source_commit()
            env_steps = meta["env_steps_per_seed"]
        return cls(
            path,
            trained,
            seeds,
            meta["run"],
            dict(zip(seeds, counts, strict=True)),
            command,
            commit,
            env_steps,
            iterations,
        )

    algorithm = property(lambda self: self.trained.meta["algorithm"])
    variant = property(lambda self: self.trained.meta["variant"])
    package_version = property(lambda self: self.trained.meta["package_version"])

    def actor_rows(self, seeds) -> object:
        """The actor's params of this part's seeds among ``seeds``, in its own order (leading axis)."""
        scenario = scenario_set("train")[:1]  # the state's shapes need any bank
        run = self.trained.load(env_params_for(scenario, self.trained.env_config()))
        rows = np.array([run.seeds.index(s) for s in self.seeds if s in seeds])
        return jax.tree.map(lambda x: np.asarray(x)[rows], run.params)

    def log_rows(self, seeds) -> dict[str, np.ndarray]:
        """The :data:`LOG_COLUMNS` of this part's seeds among ``seeds`` (the log's own row order)."""
        if isinstance(self.trained, Export):
            columns = self.trained.training_log()
            if columns is None:
                raise ExportError(f"{self.path} was exported without its training log; export it again")
        else:
            columns = _run_log(self.path, self.trained.meta)
        mine = np.isin(columns["seed"], [s for s in self.seeds if s in seeds])
        return {c: columns[c][mine] for c in LOG_COLUMNS}


def _check_one_training(parts: list[_Part]) -> None:
    """Refuse parts that are not one training split by seed, naming what differs."""
    first, seen = parts[0], list(parts[0].seeds)
    for part in parts[1:]:
        ours, theirs = (checkpoint.flat_fields({**p.description, "seeds": None}) for p in (first, part))
        fields = sorted(k for k in ours.keys() | theirs.keys() if ours.get(k) != theirs.get(k))
        fields += [
            k
            for k in ("algorithm", "variant", "package_version", "commit", "env_steps")
            if getattr(part, k) != getattr(first, k)
        ]
        if None not in (part.iterations, first.iterations) and part.iterations != first.iterations:
            fields.append("iterations done")
        if fields:
            raise ExportError(
                f"{part.path} and {first.path} are not one training split by seed: they differ in "
                f"{', '.join(fields[:8])}{' ...' if len(fields) > 8 else ''}"
            )
        shared = sorted(set(seen) & set(part.seeds))
        if shared:
            raise ExportError(f"{part.path} holds seed(s) {shared} again, which another part already holds")
        seen += part.seeds


def _run_log(run_dir: Path, meta: dict) -> dict[str, np.ndarray]:
    """The run's per-episode log, every column."""
    columns = load_log(run_dir / "episodes.npz", meta).columns()
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        raise ExportError(f"{run_dir}: its episode log lacks the column(s) {missing}; train it again")
    return columns


def _npz_bytes(columns: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **columns)
    return buf.getvalue()


def _train_command(run_dir: Path, meta: dict) -> str:
    """The ``mudpit train`` command that makes the run, with a ``--set`` per config override; refused
    when no command makes it (other pits than the training set, another world)."""
    description = meta["run"]
    training_set = scenario_set("train")
    # a description of mudpit 0.1 lists the scenarios by id alone
    on_training_set = description["scenarios"] in (
        scenario_records(training_set),
        [s.id for s in training_set],
    )
    in_default_world = same_world(description["world"], default_world())
    if not on_training_set or not in_default_world:
        raise ExportError(
            f"{run_dir} was not trained on mudpit train's training set in the default world; pass the "
            "command that trained it with --train-command"
        )
    overrides = config_overrides(
        meta["algorithm"], meta["variant"], description["config"], description["env"]
    )
    sets = "".join(f" --set {shlex.quote(f'{key}={value}')}" for key, value in overrides.items())
    variant = f" --variant {meta['variant']}" if meta["variant"] != "full" else ""
    seeds = ",".join(map(str, description["seeds"]))
    budget = f"--seeds {seeds} --episodes {description['episodes']}"
    return (
        f"mudpit train --algo {meta['algorithm']}{variant} {budget}{sets} --out {shlex.quote(str(run_dir))}"
    )
