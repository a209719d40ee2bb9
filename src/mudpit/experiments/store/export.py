"""The export format: the inference parameters of some or all seeds of a trained run, and the TAMPO
policy that ships.

``mudpit export --run runs/NAME [--seeds 0-4 | all] --out DIR`` writes a directory of three files, none
with pickle:

* ``actor.msgpack`` - the actor's flax params with a leading seed axis, one row per exported seed
  (``flax.serialization.msgpack_serialize``: plain arrays);
* ``episodes.npz`` - the exported seeds' per-episode training log, the columns of :data:`LOG_COLUMNS`
  that the report's training curves read (``np.savez_compressed``, read with ``allow_pickle=False``);
* ``policy.json`` - what they are: algorithm, variant and seeds, the run's description (algorithm
  config, env config, world, training scenarios, budget), the episodes each seed trained, the command
  that trained it, the git commit it was trained at, each other file's size and SHA-256, and
  ``description_sha256``, the SHA-256 of its own canonical JSON (sorted keys) without that field.

The actor is all inference needs; the log lets the report draw the training curve of an export as it
does a run's (:func:`read_training_log`). An export of every seed is a run's results in a few MB: the
report, ``mudpit evaluate`` and ``mudpit view`` read it as they read the run directory (whose checkpoint
also holds the critics, the optimiser states and, off-policy, the replay buffer), so a reproduction can
be shared, and reported on, without its checkpoints.

Format 1, the format of earlier exports, held one seed (``"seed": 0``, an actor without a seed axis); it is
still read, as an export of that one seed. An export written before exports carried a log still loads and
evaluates; :func:`read_training_log` then returns None.

The policy has no observation normalisation of its own: Eq. (7)'s normalisation belongs to the
environment and is fixed by the env config the description carries, so the policy is evaluated under
that config. This module reads the files and checks them: it refuses a file that was altered
(policy.json included: an edited env config or reward weight would silently change every result, as it
would in a run's checkpoint.json) and one of another format. An export without ``description_sha256``
(mudpit 0.1) is refused: export it again. :class:`mudpit.experiments.evaluation.trained.Export` loads
the policy (refusing a world other than the one it was trained in) behind the interface a run
directory has; :mod:`mudpit.experiments.training.export` writes an export.

The package ships one export, :data:`SHIPPED_POLICY`: seed 0 of a full-budget TAMPO run on the default
world (its ``policy.json`` names the command and commit). ``mudpit evaluate`` without ``--run``
evaluates it and ``mudpit run`` reports it as a one-seed run beside the recovery heuristic.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import io
import json
from pathlib import Path

import numpy as np

EXPORT_FORMAT = 2
#: Format 1 held one seed: ``"seed": s``, ``trained.episodes`` a number, the actor without a seed axis.
READ_FORMATS = (1, EXPORT_FORMAT)
ACTOR_FILE = "actor.msgpack"
LOG_FILE = "episodes.npz"
DESCRIPTION_FILE = "policy.json"
#: The field of policy.json that holds the SHA-256 of the rest of it (:func:`description_sha256`).
DESCRIPTION_HASH = "description_sha256"
#: The per-episode log columns an export carries: those the report's training curves and late-phase
#: R_TAE read (a full run's log holds more; these keep the shipped export small).
LOG_COLUMNS = ("seed", "env_steps", "success", "episode_return", "r_tae")
#: The TAMPO policy shipped as package data.
SHIPPED_POLICY = Path(str(importlib.resources.files("mudpit") / "data" / "tampo"))


class ExportError(ValueError):
    """An export that cannot be used; the message says which check failed."""


def description_sha256(payload: dict) -> str:
    """SHA-256 of the canonical JSON (sorted keys) of an export's description less its own hash field."""
    rest = {k: v for k, v in payload.items() if k != DESCRIPTION_HASH}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()


def read_description(path=SHIPPED_POLICY) -> dict:
    """An export's ``policy.json``, refused (``ExportError``) when unreadable, of another format, or
    altered since it was exported (its ``description_sha256`` differs). A format-1 description is
    returned in format 2's terms (``seeds`` a list, ``trained.episodes`` one count per seed), its
    ``format`` field kept so that the actor is read without a seed axis."""
    file = Path(path) / DESCRIPTION_FILE
    try:
        payload = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ExportError(f"exported policy {file} is unreadable ({err})") from None
    if not isinstance(payload, dict) or payload.get("format") not in READ_FORMATS or "run" not in payload:
        raise ExportError(
            f"{file} is not a mudpit exported policy of format {' or '.join(map(str, READ_FORMATS))}"
        )
    if DESCRIPTION_HASH not in payload:
        raise ExportError(
            f"{file} carries no {DESCRIPTION_HASH} (written by mudpit 0.1, or the field was removed), so its "
            "description cannot be checked; export the run again with `mudpit export`"
        )
    if payload[DESCRIPTION_HASH] != description_sha256(payload):
        raise ExportError(
            f"{file} was altered after export (its {DESCRIPTION_HASH} does not match its content): an edited "
            "config would silently change every result; restore the file or export the run again"
        )
    if payload["format"] == 1:
        trained = {**payload["trained"], "episodes": [payload["trained"]["episodes"]]}
        payload = {
            **{k: v for k, v in payload.items() if k != "seed"},
            "seeds": [payload["seed"]],
            "trained": trained,
        }
    return payload


def read_verified(path: Path, payload: dict, name: str, what: str) -> bytes:
    """The bytes of ``path/name``, refused unless their size and SHA-256 are the ``{what}_bytes`` and
    ``{what}_sha256`` that policy.json records."""
    file = path / name
    try:
        data = file.read_bytes()
    except OSError as err:
        raise ExportError(f"exported {what} {file} is missing ({err})") from None
    expected = payload.get(f"{what}_bytes")
    if len(data) != expected or hashlib.sha256(data).hexdigest() != payload.get(f"{what}_sha256"):
        raise ExportError(
            f"exported {what} {file} is truncated or corrupt ({len(data)} bytes, expected {expected}, or "
            "its SHA-256 differs from the one policy.json records)"
        )
    return data


def read_training_log(path=SHIPPED_POLICY) -> dict[str, np.ndarray] | None:
    """The exported seeds' per-episode training log, {column of :data:`LOG_COLUMNS`: array}, or None
    for an export written before exports carried one; refused (``ExportError``) when altered."""
    path = Path(path)
    payload = read_description(path)
    if "log_sha256" not in payload:
        return None
    data = read_verified(path, payload, LOG_FILE, "log")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as log:
            columns = {c: log[c] for c in LOG_COLUMNS}
    except (OSError, ValueError, KeyError) as err:  # a hash-verified file of another writer
        raise ExportError(f"exported log {path / LOG_FILE} lacks the columns {LOG_COLUMNS} ({err})") from None
    if len({len(v) for v in columns.values()}) != 1:
        raise ExportError(f"exported log {path / LOG_FILE}: its columns differ in length")
    return columns
