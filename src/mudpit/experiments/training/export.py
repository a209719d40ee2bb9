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


def export_policy(run_dir, seeds, out, *, command: str | None = None, commit: str | None = None) -> Path:
    """Write the seeds ``seeds`` (a sequence, in the order given, or None for every seed of the run in
    its own order) of the ``mudpit train`` run in ``run_dir`` as an export in ``out``.

    ``command`` defaults to the ``mudpit train`` command that makes the run (its ``--set`` overrides
    included), which exists only for a run on the training set in the default world (checked: otherwise
    pass it). ``commit`` defaults to the git commit(s) the run's checkpoint records it was trained at,
    else (a checkpoint that predates the record) that of the source tree this package runs from."""
    run_dir = Path(run_dir)
    if not checkpoint.exists(run_dir):
        raise ExportError(f"{run_dir} holds no {checkpoint.METADATA}: not a `mudpit train` run directory")
    meta = checkpoint.read_metadata(run_dir)
    description = meta.get("run")
    if description is None:
        raise ExportError(f"{run_dir}: its checkpoint predates stored run descriptions; train it again")
    seeds = list(description["seeds"]) if seeds is None else [int(s) for s in seeds]
    missing = [s for s in seeds if s not in description["seeds"]]
    if missing or not seeds or len(set(seeds)) != len(seeds):
        shown = ", ".join(map(str, missing)) if missing else f"{seeds} (distinct seeds, at least one)"
        raise ExportError(f"{run_dir} has seeds {description['seeds']}, not {shown}")
    trained = RunDirectory(run_dir, meta, str(run_dir))
    scenario = scenario_set("train")[:1]  # the state's shapes need any bank
    run = trained.load(env_params_for(scenario, trained.env_config()))
    rows = np.array([run.seeds.index(s) for s in seeds])
    actor = jax.tree.map(lambda x: np.asarray(x)[rows], run.params)
    data = serialization.msgpack_serialize(serialization.to_state_dict(actor))
    log = _seeds_log(run_dir, meta, seeds)
    recorded = ", ".join(meta.get("source_commits", []))
    payload = {
        "format": EXPORT_FORMAT,
        "algorithm": meta["algorithm"],
        "variant": meta["variant"],
        "seeds": seeds,
        "package_version": meta["package_version"],
        "trained": {
            "command": command or _train_command(run_dir, meta),
            "commit": commit or recorded or checkpoint.source_commit(),
            "episodes": [meta["episodes_per_seed"][run.seeds.index(s)] for s in seeds],
            "env_steps": meta["env_steps_per_seed"],
        },
        "run": description,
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


def _seeds_log(run_dir: Path, meta: dict, seeds: list[int]) -> bytes:
    """The :data:`LOG_COLUMNS` of the seeds' episodes in the run's log (the log's own row order), as
    compressed NPZ bytes."""
    columns = load_log(run_dir / "episodes.npz", int(meta.get("log_rows", 0))).columns()
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        raise ExportError(f"{run_dir}: its episode log lacks the column(s) {missing}; train it again")
    mine = np.isin(columns["seed"], seeds)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{c: columns[c][mine] for c in LOG_COLUMNS})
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
