"""Checkpoints without pickle: the train state's leaves in msgpack, described by a JSON file.

A checkpoint in directory ``DIR`` is

* ``DIR/state-<iteration>.msgpack`` - every leaf of the train-state pytree as a plain array, keyed by
  its path in the tree (``jax.tree_util.keystr``, e.g. ``.critic_params['params']['Dense_0']['kernel']``;
  ``flax.serialization.msgpack_serialize``: dtypes and shapes, no Python objects, nothing executable);
* ``DIR/checkpoint.json`` - what the state is: algorithm, variant, config and its hash, package version,
  the git commit(s) of the source tree that trained it, iterations and episodes done, environment steps,
  the state file's name, size and SHA-256, and ``metadata_sha256``, the SHA-256 of its own canonical JSON
  (sorted keys) without that field.

Both are written atomically and the JSON last, so a kill at any moment leaves the previous complete
checkpoint in force. Every number the JSON holds is trusted by a reader (the export takes ``log_rows``
rows of the log, the report counts ``episodes_per_seed``), so the JSON is hashed: reading it refuses
one edited by hand (``metadata_sha256`` differs; :func:`write_metadata` re-seals a deliberate edit), and
the readers of the episode log cross-check its counts against the log itself
(:func:`mudpit.experiments.store.episodes.load_log`). Loading refuses (``CheckpointError``, saying
which check failed and what to do) a missing or unreadable JSON, a state file whose size or hash
differs (truncated or corrupt), a run of another algorithm, package version or config (naming the
fields of the run description that differ), and a state whose leaf paths, shapes or dtypes differ
from the template's (naming the first path).
Keys by path, not by position, so that two leaves of one shape (the actor's and the critic's trunks)
can never trade places unnoticed when the tree changes.

Format 1 (mudpit 0.1) keyed the leaves by their index in ``jax.tree.leaves``; it is still read, in that
order, so that the runs it holds can be evaluated and exported (a 0.1 run cannot be resumed: the package
version is part of the identity). Format 2 is format 3 without ``metadata_sha256``: still read and
resumed (its counts are then cross-checked against the log only), and written as format 3 by the next
checkpoint.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np
from flax import serialization

from mudpit.experiments.store.files import atomic_write_bytes, atomic_write_text

METADATA = "checkpoint.json"
FORMAT_VERSION = 3
#: Formats :func:`load` reads: 1 keyed the leaves by index, 2 carried no ``metadata_sha256`` (module
#: docstring).
READABLE_FORMATS = (1, 2, 3)
#: The first format whose JSON carries :data:`METADATA_HASH`, and must.
HASHED_FORMAT = 3
#: The field of checkpoint.json that holds the SHA-256 of the rest of it (:func:`metadata_sha256`).
METADATA_HASH = "metadata_sha256"
#: How many differing fields a refusal names before it says how many more there are.
NAMED_DIFFERENCES = 6
#: Run-description keys that restate others (``overrides``: config and env as ``--set`` items), left out
#: of a refusal's differing fields so that each difference is named once.
RESTATED_FIELDS = ("overrides",)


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


def metadata_sha256(meta: dict) -> str:
    """SHA-256 of the canonical JSON (sorted keys) of a checkpoint's metadata less its own hash field."""
    rest = {k: v for k, v in meta.items() if k != METADATA_HASH}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()


def write_metadata(directory: Path, meta: dict) -> Path:
    """Write ``meta`` as the checkpoint.json of ``directory``, atomically, sealed by its
    :data:`METADATA_HASH` (format 3)."""
    sealed = {**meta, "format": FORMAT_VERSION}
    sealed[METADATA_HASH] = metadata_sha256(sealed)
    return atomic_write_text(Path(directory) / METADATA, json.dumps(sealed, indent=2))


def flat_fields(description: dict) -> dict[str, object]:
    """A run description as {dotted field name: value}: nested objects by ``.``, and a list of objects
    that carry an ``id`` (the scenarios) by ``[id]``, so that two descriptions can be compared field by
    field (``config.actor_lr``, ``env.timeout``, ``scenarios[pit-3].mu_base``)."""
    flat: dict[str, object] = {}

    def visit(value, name: str) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                visit(item, f"{name}.{key}" if name else str(key))
        elif isinstance(value, list) and value and all(isinstance(v, dict) and "id" in v for v in value):
            for item in value:
                visit({k: v for k, v in item.items() if k != "id"}, f"{name}[{item['id']}]")
        else:
            flat[name] = value

    visit(description, "")
    return flat


def differing_fields(stored: dict, here: dict) -> str:
    """The fields in which two run descriptions differ, as one readable clause."""
    a, b = (flat_fields({k: v for k, v in d.items() if k not in RESTATED_FIELDS}) for d in (stored, here))
    names = [k for k in sorted(a.keys() | b.keys()) if k not in a or k not in b or a[k] != b[k]]
    shown = [f"{k} {_shown(a, k)} there, {_shown(b, k)} here" for k in names]
    more = len(names) - NAMED_DIFFERENCES
    return "; ".join(shown[:NAMED_DIFFERENCES]) + (f"; and {more} more field(s)" if more > 0 else "")


def _shown(flat: dict, key: str) -> str:
    if key not in flat:
        return "absent"
    text = repr(flat[key])
    return text if len(text) <= 40 else text[:37] + "..."


def source_commit() -> str:
    """The git commit of the source tree this package runs from, marked when the package's files have
    uncommitted changes; says so when the package is not a file of a git checkout (an installed wheel,
    even one inside some other repository's folder)."""
    package = Path(__file__).resolve().parent.parent
    git = ["git", "-C", str(package)]
    try:
        tracked = subprocess.run([*git, "ls-files", "--error-unmatch", "__init__.py"], capture_output=True)
        head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True)
        dirty = subprocess.run([*git, "status", "--porcelain", "--", "."], capture_output=True)
    except OSError:  # no git on this machine
        return "unknown (git is not installed)"
    if tracked.returncode or head.returncode:
        return "unknown (not run from a git checkout)"
    return head.stdout.decode().strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")


def save(directory: Path, state, identity: Identity, progress: dict) -> Path:
    """Write ``state`` (a pytree) and its metadata; ``progress`` holds ``iterations`` and counters."""
    directory = Path(directory)
    leaves = {jax.tree_util.keystr(path): np.asarray(leaf) for path, leaf in _leaves_with_paths(state)}
    data = serialization.msgpack_serialize(leaves)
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
    write_metadata(directory, meta)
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
    if not isinstance(meta, dict) or meta.get("format") not in READABLE_FORMATS:
        raise CheckpointError(
            f"{path} is not a mudpit checkpoint of format {' or '.join(map(str, READABLE_FORMATS))}; delete "
            f"{directory} or train into another --out directory"
        )
    if meta["format"] >= HASHED_FORMAT and meta.get(METADATA_HASH) != metadata_sha256(meta):
        raise CheckpointError(
            f"{path} was altered after it was written (its {METADATA_HASH} does not match its content): an "
            f"edited count or config would silently change what is resumed, exported or reported; restore "
            f"the file, or delete {directory} and train again"
        )
    return meta


def _leaves_with_paths(tree) -> list:
    return jax.tree_util.tree_flatten_with_path(tree)[0]


def _check_identity(directory: Path, meta: dict, identity: Identity, description: dict | None) -> None:
    """Refuse a checkpoint of another run: the package version before the config, since another
    version writes other descriptions; a config refusal names the differing fields when it can."""
    for field in ("algorithm", "variant"):
        if meta.get(field) != getattr(identity, field):
            raise CheckpointError(
                f"checkpoint in {directory} is for {field} {meta.get(field)!r}, this run has "
                f"{getattr(identity, field)!r}; resume it with the command that started it, or train into "
                "another --out directory"
            )
    if meta.get("package_version") != identity.package_version:
        raise CheckpointError(
            f"checkpoint in {directory} was written by mudpit {meta.get('package_version')}, this is mudpit "
            f"{identity.package_version}; resume it with that version, or train into another --out directory"
        )
    if meta.get("config_hash") == identity.config_hash:
        return
    stored = meta.get("run")
    comparable = isinstance(stored, dict) and config_hash(stored) == meta.get("config_hash")
    if description is not None and comparable:
        why = f"its run differs from this one: {differing_fields(stored, description)}"
    else:  # no description to compare, or one edited by hand since its hash was taken
        why = f"its config_hash {meta.get('config_hash')!r} differs from this run's {identity.config_hash!r}"
    raise CheckpointError(
        f"checkpoint in {directory} is of another run ({why}); resume it with the command that started it "
        "(the same --set and --scenarios), or train into another --out directory"
    )


def load(directory: Path, template, identity: Identity, description: dict | None = None) -> tuple:
    """The saved state (with ``template``'s tree structure) and its metadata, after every check.
    ``description`` is the run description ``identity.config_hash`` hashes: when the checkpoint's hash
    differs, the refusal names the fields in which the stored description differs from it."""
    directory = Path(directory)
    meta = read_metadata(directory)
    _check_identity(directory, meta, identity, description)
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
    template_leaves = _leaves_with_paths(template)
    paths = [jax.tree_util.keystr(path) for path, _ in template_leaves]
    # format 1 keyed the leaves by index; they are matched to the template's paths in that order
    keys = [str(i) for i in range(len(paths))] if meta["format"] == 1 else paths
    if not isinstance(stored, dict):
        raise CheckpointError(f"checkpoint state {state_path} holds no arrays by name; train elsewhere")
    for key, path in zip(keys, paths, strict=True):
        if key not in stored:
            raise CheckpointError(
                f"checkpoint state {state_path} has no array at {path}, which this run's state has; it was "
                "written by other code: train elsewhere"
            )
    expected = set(keys)
    extra = [key for key in stored if key not in expected]
    if extra:
        raise CheckpointError(
            f"checkpoint state {state_path} has an array at {extra[0]}, which this run's state lacks; it was "
            "written by other code: train elsewhere"
        )
    leaves = []
    for key, path, (_, ref) in zip(keys, paths, template_leaves, strict=True):
        leaf = np.asarray(stored[key])
        ref = np.asarray(ref)
        if leaf.shape != ref.shape or leaf.dtype != ref.dtype:
            raise CheckpointError(
                f"checkpoint array {path} is {leaf.dtype}{list(leaf.shape)}, this run expects "
                f"{ref.dtype}{list(ref.shape)}; it was written by other code: train elsewhere"
            )
        leaves.append(leaf)
    return jax.tree.unflatten(jax.tree.structure(template), leaves), meta
