"""Training any algorithm on the training set: seeds in one program, checkpoints, the per-episode log.

``mudpit train --algo {tampo,ppo,sac,ddpg} [--variant ...] --seeds 0-4 --episodes 10000 --out runs/NAME``

* **Budget.** The paper trains for 10,000 episodes; the issue asks every algorithm to get the same
  number of environment steps. Both hold with one reading: ``--episodes E`` buys E x T_max environment
  steps per seed (2.56 million for the paper's 10,000 x 256), the steps E full-length episodes take.
  An agent that escapes early finishes more, shorter episodes within the same steps; every finished
  episode is logged. The steps are rounded up to whole iterations of the algorithm (each iteration is
  ``steps_per_iteration`` steps over its vmapped environments).
* **Seeds** are vmapped in one program; with several devices (``mudpit`` shows each CPU core as one)
  and a seed count they divide, the seeds are split over them with ``pmap``.
* **Chunks.** ``chunk_iterations`` iterations run in one jitted ``lax.scan``; after each chunk the
  finished episodes are extracted on the host into the columnar log and a checkpoint is written.
  Chunk boundaries are fixed multiples of ``chunk_iterations`` from the start, so a resumed run
  executes the same programs on the same states as an uninterrupted one and ends identically.
* **Files** in ``--out``: ``checkpoint.json`` + ``state-*.msgpack``
  (:mod:`mudpit.experiments.store.checkpoint`)
  and ``episodes.npz``, one array per column (seed, episode, iteration, env_steps, return, length,
  success, escape_time_s, r_tae and the iteration's scalars: losses, alpha, ...), all written
  atomically. Running the same command again resumes from the checkpoint; a different command on the
  same directory is refused, naming the fields of the run description that differ.
* **Identity.** The run description (:func:`run_description`) holds everything that shapes the run: the
  algorithm config, the env config, the ``--set`` overrides among them, the scenarios (id and
  parameters of every pit, so that another ``--scenarios`` CSV with the same ids is still another run),
  the world, seeds and budget. Its hash is the checkpoint's config hash.
* **One trainer per directory.** :func:`run_directory_lock` holds an exclusive ``flock`` on ``OUT/.lock``
  (which records the holder's PID) for the whole training, so a second ``mudpit train`` on the same
  ``--out`` is refused at once instead of overwriting the first one's episodes and state. The kernel
  drops the lock when the process ends, however it ends (``kill -9`` included), so a dead trainer never
  leaves the directory locked. POSIX only (Linux, macOS): where ``fcntl`` is missing (Windows) the run
  goes on unlocked, with a warning. Under the lock a (re)started run first removes the temporaries an
  interrupted atomic write left behind.
* **TensorBoard.** With ``tensorboardX`` installed (``pip install 'mudpit[tensorboard]'``) every finished
  chunk also goes to ``OUT/tensorboard/seed-<seed>/`` as scalars against environment steps: per
  iteration the means of its finished episodes (``episode/return``, ``episode/success_rate``,
  ``episode/escape_time_s`` over the escapes, ``episode/length``, ``episode/r_tae``) and the iteration's
  own scalars (``train/actor_loss``, ``train/alpha``, ``train/sigma``, ... whatever the algorithm logs),
  so ``tensorboard --logdir runs/`` follows a run while it trains. A chunk is written after its
  checkpoint: a resumed run never redoes a written chunk, so no step is written twice.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp

import mudpit
from mudpit.env.functional import EnvParams
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.episodes import EpisodeLog, load_log
from mudpit.experiments.store.files import (
    check_free_space,
    remove_stale_temporaries,
    writable_directory,
)
from mudpit.experiments.store.world import world_description
from mudpit.experiments.training.budget import RunPlan, plan
from mudpit.experiments.training.overrides import config_overrides
from mudpit.experiments.training.progress import Curves, TrainingBar, recent_mean

#: The lock file of a run directory (:func:`run_directory_lock`).
LOCK_FILE = ".lock"


def scenario_records(scenarios) -> list[dict]:
    """The parameters that make each pit (Eqs. 1-4 and its noise seed), with its id, as JSON."""
    keys = ("id", "mu_base", "b_m", "a_m", "depth", "noise_seed")
    return [{k: getattr(s, k) for k in keys} for s in scenarios]


def run_description(algo, run: RunPlan, env_params: EnvParams) -> dict:
    """Everything that shapes the run, as JSON: hashed into the checkpoint's identity and stored beside
    it (``checkpoint.json``'s ``run``), so that evaluation can rebuild the algorithm and its MDP.
    ``overrides`` repeats, as ``--set`` items, where ``config`` and ``env`` depart from the defaults."""
    config, env = dataclasses.asdict(algo.config), env_params.config.to_dict()
    return {
        "algorithm": algo.name,
        "config": config,
        "env": env,
        "overrides": config_overrides(algo.name, run.variant, config, env),
        "scenarios": scenario_records(env_params.bank.scenarios),
        "world": world_description(env_params.tuning),
        "seeds": list(run.seeds),
        "episodes": run.episodes,
        "chunk_iterations": run.chunk_iterations,
    }


def _identity(algo, run: RunPlan, description: dict) -> checkpoint.Identity:
    return checkpoint.Identity(
        algorithm=algo.name,
        variant=run.variant,
        config_hash=checkpoint.config_hash(description),
        package_version=mudpit.__version__,
    )


#: Run directories (resolved) this process holds the lock of, so that ``mudpit train`` can take the lock
#: before it builds the scenario bank and :func:`train` take it again inside (a second ``flock`` through
#: another descriptor would be refused by the first, even in one process).
_HELD_LOCKS: set[Path] = set()


@contextlib.contextmanager
def run_directory_lock(out):
    """Hold the exclusive lock of the run directory ``out`` (created if absent, checked writable) for
    the ``with`` block; refused at once (``ValueError`` naming the holder's PID) while another process
    holds it. Re-entrant within a process. See the module docstring."""
    directory = writable_directory(out, "run directory (--out)")
    key = directory.resolve()
    if key in _HELD_LOCKS:  # the outer block holds it, and releases it
        yield directory
        return
    try:
        import fcntl
    except ImportError:
        warnings.warn(
            "this platform has no flock: the run directory is not locked, so start only one training in "
            f"{directory}",
            RuntimeWarning,
            stacklevel=3,
        )
        yield directory
        return
    fd = os.open(key / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
        os.close(fd)
        who = f"another process (PID {holder})" if holder.isdigit() else "another process"
        raise ValueError(
            f"{who} is training in {directory} (it holds {directory / LOCK_FILE}); wait for it to finish "
            "or stop it, or train into another --out directory"
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _HELD_LOCKS.add(key)
    try:
        yield directory
    finally:
        _HELD_LOCKS.discard(key)
        os.ftruncate(fd, 0)  # a PID in an unlocked file would only mislead
        os.close(fd)  # closing the descriptor releases the lock


@contextlib.contextmanager
def run_reading_lock(run_dir):
    """Hold a shared lock of ``run_dir``'s ``.lock`` while the block reads the run (an export), so that
    no training writes it meanwhile; refused at once (``ValueError``) while one does. Readers share the
    lock; a directory without a lock file (an export, a copy, a read-only folder) is read unlocked."""
    path = Path(run_dir) / LOCK_FILE
    try:
        import fcntl

        fd = os.open(path, os.O_RDONLY)
    except (ImportError, FileNotFoundError, PermissionError):
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            who = f" (PID {holder})" if holder.isdigit() else ""
            raise ValueError(
                f"a training{who} is writing {run_dir}; read it when that training has finished or been "
                "stopped (the same command resumes it)"
            ) from None
        yield
    finally:
        os.close(fd)


# ---- the compiled programs ------------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _programs(algo, n_seeds: int) -> _Programs:
    """One compiled set per (algorithm config, seed count) per process: a resumed or repeated run in
    the same process (tests, notebooks) reuses the executables."""
    return _Programs(algo, n_seeds)


class _Programs:
    """The jitted, seed-batched init and chunk of iterations; pmapped over devices when they divide the
    seeds. Leaves of the train state are (devices, seeds per device, ...) or (seeds, ...)."""

    def __init__(self, algo, n_seeds: int):
        self.algo = algo
        n_dev = jax.local_device_count()
        self.devices = n_dev if n_dev > 1 and n_seeds % n_dev == 0 else 1
        iteration = jax.vmap(algo.iteration, in_axes=(0, None))

        def chunk(ts, env_params, length):
            return jax.lax.scan(lambda s, _: iteration(s, env_params), ts, None, length=length)

        if self.devices > 1:
            self._chunk = jax.pmap(chunk, in_axes=(0, None, None), static_broadcasted_argnums=2)
        else:
            self._chunk = jax.jit(chunk, static_argnums=2)

    def init(self, seeds, env_params):
        """Every seed's initial train state, stacked. Seed by seed and not compiled: it runs once, and a
        jitted, vmapped init compiled for minutes here (the orthogonal initialisers' QR under vmap)."""
        states = [self.algo.init(jax.random.PRNGKey(s), env_params) for s in seeds]
        stack = lambda *leaves: jnp.stack(leaves)  # noqa: E731
        ts = jax.tree.map(stack, *states)
        if self.devices > 1:
            ts = jax.tree.map(lambda x: x.reshape((self.devices, -1, *x.shape[1:])), ts)
        return ts

    def chunk(self, ts, env_params, length: int):
        """(train state, logs with leaves (length, seeds, ...))."""
        ts, logs = self._chunk(ts, env_params, length)
        if self.devices > 1:  # (devices, length, seeds/devices, ...) -> (length, seeds, ...)
            logs = jax.tree.map(lambda x: jnp.moveaxis(x, 0, 1).reshape((x.shape[1], -1, *x.shape[3:])), logs)
        return ts, logs


# ---- the run --------------------------------------------------------------------------------------------


#: Bytes the episode log may grow by in one chunk, allowed for beside its size so far (a chunk of the
#: paper's budget finishes a few hundred episodes of ~100 bytes).
LOG_GROWTH_BYTES = 4 << 20


def _chunk_output_bytes(ts, log: EpisodeLog) -> int:
    """What a chunk writes beside the files it replaces (each is written in full before the old one
    goes): the state's arrays (the msgpack file is their bytes and a little framing) and the log."""
    state = sum(leaf.nbytes for leaf in jax.tree.leaves(ts))  # no copy off the device
    logged = sum(v.nbytes for part in log.parts for v in part.values())
    return int(1.01 * state) + logged + LOG_GROWTH_BYTES


@dataclass
class TrainResult:
    plan: RunPlan
    episodes_per_seed: list[int]
    env_steps_per_seed: int
    wall_s: float  # this call's
    total_wall_s: float  # every call's, up to the last checkpoint (the checkpoint's ``total_wall_s``)
    final_success_rate: float  # over the last ``window`` episodes of every seed
    log_path: Path
    resumed_from_iteration: int


def train(
    algo,
    env_params: EnvParams,
    seeds,
    episodes: int,
    out: str | Path,
    chunk_iterations: int | None = None,
    variant: str = "full",
    show_progress: bool = True,
    stop_after_chunks: int | None = None,
    success_window: int = 500,
    tensorboard: bool = True,
) -> TrainResult:
    """Train ``algo`` for the ``episodes`` budget on every seed, resuming from ``out`` if it holds a
    checkpoint of the same run. ``chunk_iterations`` defaults to ~``CHUNK_STEPS`` steps per chunk.
    ``stop_after_chunks`` ends early (tests, benchmarks); the run stays resumable. ``tensorboard``
    writes the curves to ``out/tensorboard/`` when tensorboardX is installed (module docstring).
    ``out`` is locked for the whole call (:func:`run_directory_lock`)."""
    run = plan(algo, env_params, seeds, episodes, chunk_iterations, variant)
    with run_directory_lock(out) as out:
        remove_stale_temporaries(out)
        description = run_description(algo, run, env_params)
        identity = _identity(algo, run, description)
        programs = _programs(algo, len(run.seeds))
        ts = programs.init(run.seeds, env_params)
        done_iterations, log, earlier_s, commits = 0, EpisodeLog(), 0.0, []
        if checkpoint.exists(out):
            ts, meta = checkpoint.load(out, ts, identity, description)
            done_iterations = int(meta["iterations"])
            log = load_log(out / "episodes.npz", meta)
            # A checkpoint written before the field existed counts its earlier sittings as 0 s.
            earlier_s = float(meta.get("total_wall_s", 0.0))
            commits = list(meta.get("source_commits", []))
        here = checkpoint.source_commit()
        if commits[-1:] != [here]:
            commits.append(here)
        resumed_from = done_iterations
        t_start = time.perf_counter()
        total_wall_s = earlier_s
        bar = TrainingBar(run, done_iterations * algo.steps_per_iteration, log, success_window, show_progress)
        curves = Curves(out, run.seeds, done_iterations * algo.steps_per_iteration, tensorboard)
        chunks_run = 0
        with bar, curves:
            while done_iterations < run.iterations:
                if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
                    break
                length = min(run.chunk_iterations, run.iterations - done_iterations)
                check_free_space(out, _chunk_output_bytes(ts, log), "the next checkpoint")
                t0 = time.perf_counter()
                ts, logs = programs.chunk(ts, env_params, length)
                jax.block_until_ready(ts)
                rows = log.add(logs, run.seeds, done_iterations, algo.steps_per_iteration)
                first_iteration, done_iterations = done_iterations, done_iterations + length
                total_wall_s = earlier_s + time.perf_counter() - t_start
                log.save(out / "episodes.npz")
                checkpoint.save(
                    out,
                    ts,
                    identity,
                    {
                        "iterations": done_iterations,
                        "env_steps_per_seed": done_iterations * algo.steps_per_iteration,
                        "episodes_per_seed": log.episodes_per_seed(run.seeds),
                        "log_rows": len(log),
                        "run": description,
                        "devices": programs.devices,  # leaves are (devices, seeds per device, ...) when > 1
                        # Wall time of every sitting up to this checkpoint (work lost to a kill not counted).
                        "total_wall_s": round(total_wall_s, 1),
                        # The source tree of each sitting, in order (one entry while they are all the same).
                        "source_commits": commits,
                    },
                )
                # after the checkpoint: a chunk in the event files is never redone by a resumed run
                curves.add(rows, logs.scalars, first_iteration, length, algo.steps_per_iteration)
                chunks_run += 1
                bar.update(length * algo.steps_per_iteration, log, logs, time.perf_counter() - t0)
        cols = log.columns()
        return TrainResult(
            plan=run,
            episodes_per_seed=log.episodes_per_seed(run.seeds),
            env_steps_per_seed=done_iterations * algo.steps_per_iteration,
            wall_s=time.perf_counter() - t_start,
            total_wall_s=total_wall_s,
            final_success_rate=recent_mean(cols, run.seeds, success_window, "success"),
            log_path=out / "episodes.npz",
            resumed_from_iteration=resumed_from,
        )
