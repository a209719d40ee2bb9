"""What a training shows while it runs: the TensorBoard curves (with tensorboardX) and the progress bar."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mudpit.experiments.store.episodes import EpisodeLog
    from mudpit.experiments.training.budget import RunPlan

#: TensorBoard event files of a run, one folder per seed, under its directory.
TENSORBOARD_DIR = "tensorboard"
#: TensorBoard tag of each episode column's per-iteration mean (escape time: over the escapes only).
TENSORBOARD_EPISODE_TAGS = {
    "episode_return": "episode/return",
    "success": "episode/success_rate",
    "escape_time_s": "episode/escape_time_s",
    "length": "episode/length",
    "r_tae": "episode/r_tae",
}


def recent_means(cols: dict, seeds, window: int, column: str) -> list[float]:
    """Each seed's mean ``column`` over its last ``window`` episodes (seeds without episodes left out)."""
    if not cols:
        return []
    mine = (cols[column][cols["seed"] == seed] for seed in seeds)
    return [float(np.mean(m[-window:])) for m in mine if len(m)]


def recent_mean(cols: dict, seeds, window: int, column: str) -> float:
    """The mean over seeds of each seed's mean ``column`` over its last ``window`` episodes."""
    means = recent_means(cols, seeds, window, column)
    return float(np.mean(means)) if means else float("nan")


#: Whether this process has said that TensorBoard curves need tensorboardX (said once, not per run).
_TENSORBOARD_NOTE_SHOWN = False


class Curves:
    """TensorBoard event files of a run, one writer per seed (module docstring); does nothing without
    tensorboardX, after saying once per process how to get the curves."""

    def __init__(self, out: Path, seeds, steps_done: int, enabled: bool):
        self.seeds = tuple(seeds)
        self.writers = {}
        if not enabled:
            return
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            global _TENSORBOARD_NOTE_SHOWN
            if not _TENSORBOARD_NOTE_SHOWN:
                print("training curves in TensorBoard need `pip install 'mudpit[tensorboard]'`", flush=True)
                _TENSORBOARD_NOTE_SHOWN = True
            return
        # tensorboardX names a file by the second and the host and truncates one of that name: the
        # sitting's first step keeps two sittings that start within one second apart
        self.writers = {
            s: SummaryWriter(
                logdir=str(out / TENSORBOARD_DIR / f"seed-{s}"), filename_suffix=f".from-{steps_done}"
            )
            for s in self.seeds
        }

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for writer in self.writers.values():
            writer.close()

    def add(self, rows: dict, scalars: dict, first_iteration: int, length: int, steps_per_iteration: int):
        """One chunk of ``length`` iterations: per seed and iteration, its scalars (leaves (length, S))
        and the means of the episodes (``rows``, :meth:`EpisodeLog.add`'s) that finished in it, at the
        iteration's env steps."""
        if not self.writers:
            return
        scalars = {name: np.asarray(value) for name, value in scalars.items()}
        for k, seed in enumerate(self.seeds):
            writer = self.writers[seed]
            mine = rows["seed"] == seed
            for c in range(length):
                step = (first_iteration + c + 1) * steps_per_iteration
                for name, value in scalars.items():
                    writer.add_scalar(f"train/{name}", float(value[c, k]), step)
                finished = mine & (rows["iteration"] == first_iteration + c)
                for column, tag in TENSORBOARD_EPISODE_TAGS.items():
                    values = rows[column][finished].astype(np.float64)
                    values = values[np.isfinite(values)]  # escape time: NaN unless escaped
                    if len(values):
                        writer.add_scalar(tag, float(np.mean(values)), step)
            writer.flush()


class TrainingBar:
    """A rich progress bar over the step budget: episodes, and over the last ``window`` episodes of
    every seed (this sitting's or earlier: the whole run's log) success and return; alpha, steps/s."""

    def __init__(self, run: RunPlan, steps_done: int, log: EpisodeLog, window: int, enabled: bool):
        self.enabled = enabled
        self.run = run
        self.window = window
        self.total = run.env_steps_per_seed * len(run.seeds)
        self.done = steps_done * len(run.seeds)
        if enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("{task.fields[stats]}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
            )
            stats = f"{self._recent(log)}  compiling..." if len(log) else "compiling..."
            self.task = self.progress.add_task(
                f"{run.algorithm}/{run.variant}", total=self.total, completed=self.done, stats=stats
            )

    def __enter__(self):
        if self.enabled:
            self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        if self.enabled:
            self.progress.__exit__(*exc)

    def _recent(self, log: EpisodeLog) -> str:
        cols = log.columns()
        sr = recent_mean(cols, self.run.seeds, self.window, "success")
        ret = recent_mean(cols, self.run.seeds, self.window, "episode_return")
        return f"episodes {len(log):,}  success {100 * sr:5.1f}%  return {ret:8.1f}"

    def update(self, steps_per_seed: int, log: EpisodeLog, logs, seconds: float) -> None:
        if not self.enabled:
            return
        alpha = float(np.mean(np.asarray(logs.scalars["alpha"]))) if "alpha" in logs.scalars else float("nan")
        steps = steps_per_seed * len(self.run.seeds)
        stats = f"{self._recent(log)}  alpha {alpha:.4f}  {steps / max(seconds, 1e-9):,.0f} steps/s"
        self.progress.update(self.task, advance=steps, stats=stats)
