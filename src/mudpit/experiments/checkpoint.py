"""Checkpoints without pickle: the train state's leaves in msgpack, described by a JSON file.

A checkpoint in directory ``DIR`` is

* ``DIR/state-<iteration>.msgpack`` - every leaf of the train-state pytree as a plain array
  (``flax.serialization.msgpack_serialize``: dtypes and shapes, no Python objects, nothing executable);
* ``DIR/checkpoint.json`` - what the state is: algorithm, variant, config and its hash, package version,
  iterations and episodes done, environment steps, the state file's name, size and SHA-256.

Both are written atomically and the JSON last, so a kill at any moment leaves the previous complete
checkpoint in force. Loading refuses (``CheckpointError``, saying which check failed and what to do) a
missing or unreadable JSON, a state file whose size or hash differs (truncated or corrupt), a run of
another algorithm, config or package version, and a state whose leaves do not match the template's
structure, shapes or dtypes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np
from flax import serialization

from mudpit.experiments.io import atomic_write_bytes, atomic_write_text

METADATA = "checkpoint.json"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed; the message says which check failed and what to do."""


@dataclass(frozen=True)
class Identity:
    """What must match for a checkpoint to be resumed by a run."""

    algorithm: str
    variant: str
    config_hash: str
    package_version: str


def config_hash(payload: dict) -> str:
    """SHA-256 (first 16 hex digits) of a JSON-able description of everything that shapes the run."""
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:16]


def save(directory: Path, state, identity: Identity, progress: dict) -> Path:
    """Write ``state`` (a pytree) and its metadata; ``progress`` holds ``iterations`` and counters."""
    directory = Path(directory)
    leaves = [np.asarray(leaf) for leaf in jax.tree.leaves(state)]
    data = serialization.msgpack_serialize({str(i): leaf for i, leaf in enumerate(leaves)})
    name = f"state-{int(progress['iterations']):06d}.msgpack"
    atomic_write_bytes(directory / name, data)
    meta = {
        "format": FORMAT_VERSION,
        **identity.__dict__,
        **progress,
        "state_file": name,
        "state_bytes": len(data),
        "state_sha256": hashlib.sha256(data).hexdigest(),
        "leaves": len(leaves),
    }
    previous = read_metadata(directory) if (directory / METADATA).exists() else None
    atomic_write_text(directory / METADATA, json.dumps(meta, indent=2))
    if previous is not None and previous.get("state_file") not in (None, name):
        (directory / previous["state_file"]).unlink(missing_ok=True)
    return directory / METADATA


def exists(directory: Path) -> bool:
    return (Path(directory) / METADATA).exists()


def read_metadata(directory: Path) -> dict:
    """The checkpoint's JSON description, refused (``CheckpointError``) when unreadable or of another
    format."""
    path = Path(directory) / METADATA
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(
            f"checkpoint metadata {path} is unreadable ({err}); the run cannot be resumed: delete "
            f"{directory} or train into another --out directory"
        ) from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path} is not a mudpit checkpoint of format {FORMAT_VERSION}; delete {directory} or train into "
            "another --out directory"
        )
    return meta


def load(directory: Path, template, identity: Identity) -> tuple[object, dict]:
    """The saved state (with ``template``'s tree structure) and its metadata, after every check."""
    directory = Path(directory)
    meta = read_metadata(directory)
    for field, expected in identity.__dict__.items():
        found = meta.get(field)
        if found != expected:
            raise CheckpointError(
                f"checkpoint in {directory} is for {field} {found!r}, this run has {expected!r}; resume it "
                f"with the command that started it, or train into another --out directory"
            )
    state_path = directory / str(meta.get("state_file"))
    try:
        data = state_path.read_bytes()
    except OSError as err:
        raise CheckpointError(
            f"checkpoint state {state_path} is missing ({err}); delete {directory} or train elsewhere"
        ) from err
    if len(data) != meta.get("state_bytes") or hashlib.sha256(data).hexdigest() != meta.get("state_sha256"):
        raise CheckpointError(
            f"checkpoint state {state_path} is truncated or corrupt ({len(data)} bytes, expected "
            f"{meta.get('state_bytes')}, or its SHA-256 differs); delete {directory} and train again"
        )
    try:
        stored = serialization.msgpack_restore(data)
    except Exception as err:  # msgpack raises several types for damaged input
        raise CheckpointError(f"checkpoint state {state_path} cannot be decoded ({err}); delete it") from err
    template_leaves, treedef = jax.tree.flatten(template)
    if not isinstance(stored, dict) or len(stored) != len(template_leaves):
        raise CheckpointError(
            f"checkpoint state {state_path} has {len(stored) if isinstance(stored, dict) else '?'} arrays, "
            f"this run's state has {len(template_leaves)}; it was written by other code: train elsewhere"
        )
    leaves = []
    for i, ref in enumerate(template_leaves):
        leaf = np.asarray(stored[str(i)])
        ref = np.asarray(ref)
        if leaf.shape != ref.shape or leaf.dtype != ref.dtype:
            raise CheckpointError(
                f"checkpoint array {i} is {leaf.dtype}{list(leaf.shape)}, this run expects "
                f"{ref.dtype}{list(ref.shape)}; it was written by other code: train elsewhere"
            )
        leaves.append(leaf)
    return jax.tree.unflatten(treedef, leaves), meta
