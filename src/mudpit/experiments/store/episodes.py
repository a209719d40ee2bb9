"""The per-episode log of a training (``episodes.npz``): columns of finished episodes, grown chunk by
chunk, saved atomically, and read back only as far as its checkpoint counts it.

It lives in the store because training writes it and evaluation, export, the report and ``reproduce
--status`` read it (each checks its counts against the checkpoint the same way).
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import jax
import numpy as np

from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.files import atomic_write_bytes, load_error_text

#: Episode columns of the log, from each finished (step, env) of an IterationLog.
EPISODE_COLUMNS = ("episode_return", "length", "success", "escape_time_s", "r_tae")


class EpisodeLog:
    """Columns of finished episodes, grown chunk by chunk, saved as NPZ."""

    def __init__(self, columns: dict[str, np.ndarray] | None = None):
        self.parts: list[dict[str, np.ndarray]] = [columns] if columns else []

    def __len__(self) -> int:
        return sum(len(p["seed"]) for p in self.parts)

    def add(self, logs, seeds, first_iteration: int, steps_per_iteration: int) -> dict[str, np.ndarray]:
        """Append the finished episodes of a chunk's logs (leaves (C, S, T, N)); returns the new rows."""
        ep = jax.tree.map(np.asarray, logs.episodes)
        scalars = {k: np.asarray(v) for k, v in logs.scalars.items()}  # (C, S)
        hits = np.nonzero(ep.finished)  # (chunk, seed, step, env) indices in C order: time-ordered
        order = np.lexsort((np.arange(len(hits[0])), hits[1]))  # stable sort by seed
        idx = tuple(i[order] for i in hits)
        c, s = idx[0], idx[1]
        rows = {
            "seed": np.asarray(seeds)[s].astype(np.int32),
            "iteration": (first_iteration + c).astype(np.int32),
            "env_steps": ((first_iteration + c + 1) * steps_per_iteration).astype(np.int64),
        }
        for name in EPISODE_COLUMNS:
            rows[name] = getattr(ep, name)[idx]
        for name, value in scalars.items():
            rows[name] = value[c, s]
        counts = self.episodes_per_seed(seeds)
        rows["episode"] = np.zeros(len(s), np.int32)
        for k, seed in enumerate(seeds):
            mine = rows["seed"] == seed
            rows["episode"][mine] = counts[k] + np.arange(int(mine.sum()))
        self.parts.append(rows)
        return rows

    def episodes_per_seed(self, seeds) -> list[int]:
        return [int(sum(np.sum(p["seed"] == seed) for p in self.parts)) for seed in seeds]

    def columns(self) -> dict[str, np.ndarray]:
        if not self.parts:
            return {}
        return {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}

    def save(self, path: Path) -> None:
        buf = io.BytesIO()
        np.savez(buf, **self.columns())
        atomic_write_bytes(path, buf.getvalue())


def load_log(path: Path, meta: dict) -> EpisodeLog:
    """The rows of a saved log that the checkpoint ``meta`` counts (its ``log_rows``: a kill between the
    log and the checkpoint leaves extra rows of the chunk that the resumed run will redo), refused
    (``CheckpointError``) unless the log agrees with every count ``meta`` gives of it: ``log_rows`` is
    the number of its rows of the iterations done (``iteration`` below ``iterations``, a prefix: chunks
    are appended in order), and ``episodes_per_seed`` their count per seed of the run. A checkpoint
    without some of these fields (older, or a benchmark's) is checked on those it has."""
    rows = int(meta.get("log_rows", 0))
    if rows == 0 and not path.exists():  # a chunk that finished no episode may leave none
        return EpisodeLog()
    try:
        with np.load(path, allow_pickle=False) as f:
            columns = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise checkpoint.CheckpointError(
            f"episode log {path} is missing; restore it, or delete {path.parent} and train again"
        ) from None
    # a damaged zip raises BadZipFile, a damaged member ValueError, EOFError or OSError
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise checkpoint.CheckpointError(
            f"episode log {path} is truncated or corrupt ({load_error_text(err)}); restore it from a copy, "
            f"or delete {path.parent} and train again"
        ) from None
    if not columns and rows == 0:  # the log of no episode holds no column
        return EpisodeLog()
    if "seed" not in columns or any(len(v) < rows for v in columns.values()):
        raise checkpoint.CheckpointError(
            f"episode log {path} holds fewer than the checkpoint's {rows} rows; delete {path.parent}"
        )
    mismatch = _log_count_mismatch(columns, rows, meta)
    if mismatch:
        raise checkpoint.CheckpointError(
            f"episode log {path} does not match its checkpoint ({mismatch}): one of them was altered or "
            f"replaced; restore both from a copy, or delete {path.parent} and train again"
        )
    return EpisodeLog({k: v[:rows] for k, v in columns.items()})


def _log_count_mismatch(columns: dict[str, np.ndarray], rows: int, meta: dict) -> str | None:
    """How the log's own counts differ from those the checkpoint states of it, or None."""
    if "iteration" in columns and "iterations" in meta:
        done = int(np.sum(columns["iteration"] < int(meta["iterations"])))
        in_order = bool(np.all(columns["iteration"][:rows] < int(meta["iterations"])))
        if done != rows or not in_order:
            return f"{done} rows of its {meta['iterations']} iterations, log_rows {rows}"
    counts = meta.get("episodes_per_seed")
    seeds = (meta.get("run") or {}).get("seeds")
    if counts is not None and seeds is not None:
        held = [int(np.sum(columns["seed"][:rows] == seed)) for seed in seeds]
        if held != list(counts) or sum(held) != rows:
            return f"episodes per seed {seeds}: {held} in the log, {list(counts)} in the checkpoint"
    return None
