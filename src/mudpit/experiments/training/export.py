"""``mudpit export --run runs/NAME [--seeds 0-4 | all] --out DIR``: seeds of a trained run as an export.

The files and their checks are :mod:`mudpit.experiments.store.export`'s.
"""

from __future__ import annotations

import hashlib
import io
import json
import shlex
from pathlib import Path

import jax
import numpy as np
from flax import serialization

from mudpit.experiments.evaluation.evaluate import env_params_for
from mudpit.experiments.evaluation.trained import RunDirectory
from mudpit.experiments.store import checkpoint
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
from mudpit.experiments.training.train import load_log, scenario_records
from mudpit.terrain.scenarios import scenario_set


def export_policy(run_dirs, seeds, out, *, command: str | None = None, commit: str | None = None) -> Path:
    """Write the seeds ``seeds`` (a sequence, in the order given, or None for every seed of the run in
    its own order) of the ``mudpit train`` run in ``run_dirs`` as an export in ``out``.

    ``run_dirs`` is one run directory, or several that are one training split by seed: runs whose
    descriptions agree in everything but their (disjoint) seeds, trained by one package version at the
    same commit(s). A seed's training depends on its own seed alone (its key is ``PRNGKey(seed)``), so
    seeds trained in two processes, as a sitting's time allows, are the seeds of one training; their
    export lists the seeds in the order of ``run_dirs``, and the command is each part's, joined by
    ``&&``.

    ``command`` defaults to the ``mudpit train`` command(s) that make the run (its ``--set`` overrides
    included), which exist only for a run on the training set in the default world (checked: otherwise
    pass it). ``commit`` defaults to the git commit(s) the run's checkpoint records it was trained at,
    else (a checkpoint that predates the record) that of the source tree this package runs from."""
    dirs = [Path(run_dirs)] if isinstance(run_dirs, str | Path) else [Path(d) for d in run_dirs]
    parts = [_read_part(d) for d in dirs]
    meta, description = parts[0]
    _check_one_training(dirs, parts)
    trained_seeds = [s for _, d in parts for s in d["seeds"]]
    seeds = trained_seeds if seeds is None else [int(s) for s in seeds]
    missing = [s for s in seeds if s not in trained_seeds]
    if missing or not seeds or len(set(seeds)) != len(seeds):
        shown = ", ".join(map(str, missing)) if missing else f"{seeds} (distinct seeds, at least one)"
        where = dirs[0] if len(dirs) == 1 else " + ".join(map(str, dirs))
        raise ExportError(f"{where} has seeds {trained_seeds}, not {shown}")
    scenario = scenario_set("train")[:1]  # the state's shapes need any bank
    actors, order, episodes, logs, commands = [], [], {}, [], []
    for run_dir, (part_meta, part) in zip(dirs, parts, strict=True):
        mine = [s for s in seeds if s in part["seeds"]]
        if not mine:
            continue
        trained = RunDirectory(run_dir, part_meta, str(run_dir))
        run = trained.load(env_params_for(scenario, trained.env_config()))
        rows = np.array([run.seeds.index(s) for s in mine])
        actors.append(jax.tree.map(lambda x, rows=rows: np.asarray(x)[rows], run.params))
        order += mine
        episodes.update({s: part_meta["episodes_per_seed"][run.seeds.index(s)] for s in mine})
        logs.append(_seeds_log(run_dir, part_meta, mine))
        if command is None:
            commands.append(_train_command(run_dir, part_meta))
    in_order = np.array([order.index(s) for s in seeds])
    actor = jax.tree.map(lambda *rows: np.concatenate(rows)[in_order], *actors)
    data = serialization.msgpack_serialize(serialization.to_state_dict(actor))
    log = _npz_bytes({c: np.concatenate([part[c] for part in logs]) for c in LOG_COLUMNS})
    recorded = ", ".join(meta.get("source_commits", []))
    payload = {
        "format": EXPORT_FORMAT,
        "algorithm": meta["algorithm"],
        "variant": meta["variant"],
        "seeds": seeds,
        "package_version": meta["package_version"],
        "trained": {
            "command": command or " && ".join(commands),
            "commit": commit or recorded or checkpoint.source_commit(),
            "episodes": [episodes[s] for s in seeds],
            "env_steps": meta["env_steps_per_seed"],
        },
        "run": {**description, "seeds": trained_seeds},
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


def _read_part(run_dir: Path) -> tuple[dict, dict]:
    """The checkpoint metadata of the run in ``run_dir`` and its stored description."""
    if not checkpoint.exists(run_dir):
        raise ExportError(f"{run_dir} holds no {checkpoint.METADATA}: not a `mudpit train` run directory")
    meta = checkpoint.read_metadata(run_dir)
    if meta.get("run") is None:
        raise ExportError(f"{run_dir}: its checkpoint predates stored run descriptions; train it again")
    return meta, meta["run"]


def _check_one_training(dirs: list[Path], parts: list[tuple[dict, dict]]) -> None:
    """Refuse runs that are not one training split by seed, naming what differs."""
    first_meta, first = parts[0]
    seen = list(first["seeds"])
    for run_dir, (meta, description) in zip(dirs[1:], parts[1:], strict=True):
        ours, theirs = (checkpoint.flat_fields({**d, "seeds": None}) for d in (first, description))
        fields = sorted(k for k in ours.keys() | theirs.keys() if ours.get(k) != theirs.get(k))
        fields += [
            k
            for k in ("algorithm", "variant", "package_version", "source_commits", "iterations")
            if meta.get(k) != first_meta.get(k)
        ]
        if fields:
            raise ExportError(
                f"{run_dir} and {dirs[0]} are not one training split by seed: they differ in "
                f"{', '.join(fields[:8])}{' ...' if len(fields) > 8 else ''}"
            )
        shared = sorted(set(seen) & set(description["seeds"]))
        if shared:
            raise ExportError(f"{run_dir} trains seed(s) {shared} again, which another part already holds")
        seen += description["seeds"]


def _seeds_log(run_dir: Path, meta: dict, seeds: list[int]) -> dict[str, np.ndarray]:
    """The :data:`LOG_COLUMNS` of the seeds' episodes in the run's log (the log's own row order)."""
    columns = load_log(run_dir / "episodes.npz", int(meta.get("log_rows", 0))).columns()
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        raise ExportError(f"{run_dir}: its episode log lacks the column(s) {missing}; train it again")
    mine = np.isin(columns["seed"], seeds)
    return {c: columns[c][mine] for c in LOG_COLUMNS}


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
            "command that trained it"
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
