"""The report's evaluations, each cached under the key it was computed with, and its progress log."""

from __future__ import annotations

import contextlib
import json
import sys
import time
from pathlib import Path

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.manoeuvres import FAMILY, ScriptedManoeuvre
from mudpit.env.config import EnvConfig
from mudpit.experiments.evaluation.evaluate import (
    env_params_for,
    evaluate,
    evaluate_ceiling,
    evaluation_config,
    scenarios_of,
)
from mudpit.experiments.report.runs import OPEN_LOOP, REFERENCES, Run
from mudpit.experiments.store.files import atomic_write_text
from mudpit.experiments.store.world import default_world

#: The test sets a report evaluates.
EVAL_SETS = ("interp", "extrap")
#: Bump when a cached evaluation's content changes meaning, so that older caches are recomputed.
CACHE_FORMAT = 1


# ---- evaluations and their cache ---------------------------------------------------------------------------


def cached(path: Path, key: dict, compute, say) -> tuple[dict, bool]:
    """The result stored at ``path`` if it was computed under ``key``; otherwise ``compute()``, stored
    atomically with its key. Returns (result, reused)."""
    if path.exists():
        try:
            stored = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            stored = None
            say(f"  {path.name}: unreadable, evaluating again")
        if isinstance(stored, dict) and stored.get("cache_key") == key:
            return stored, True
    res = compute()
    res["cache_key"] = key
    atomic_write_text(path, json.dumps(res))
    return res, False


def run_key(run: Run, scenario_ids: list[str], reps: int) -> dict:
    return {
        "format": CACHE_FORMAT,
        **run.identity(),
        "world": default_world(),
        "scenarios": scenario_ids,
        "reps": reps,
    }


def reference_key(config: EnvConfig, scenario_ids: list[str], reps: int) -> dict:
    import mudpit

    return {
        "format": CACHE_FORMAT,
        "package_version": mudpit.__version__,
        "env_config": config.to_dict(),
        "world": default_world(),
        "scenarios": scenario_ids,
        "reps": reps,
    }


def common_config(runs: list[Run]) -> EnvConfig:
    """The evaluation MDP every run shares (``EnvConfig()`` without runs); refuses a mix."""
    configs = {}
    for run in runs:
        configs.setdefault(json.dumps(run.env_config().to_dict(), sort_keys=True), []).append(run.name)
    if len(configs) > 1:
        groups = "; ".join(", ".join(names) for names in configs.values())
        raise ValueError(
            f"the runs were trained in different MDPs (EnvConfig), grouped: {groups}; a report compares "
            "policies on the same episodes: report each group from its own --runs directory"
        )
    return runs[0].env_config() if runs else evaluation_config(EnvConfig())


def evaluation_path(out_dir, name: str, set_name: str) -> Path:
    """Where a report in ``out_dir`` keeps the evaluation of run (or reference) ``name`` on a set."""
    return Path(out_dir) / "eval" / f"{name}.{set_name}.json"


def evaluate_all(
    runs, config: EnvConfig, sets, scenario_limit, reps: int, say, references=REFERENCES
) -> dict:
    """{(name, set): result} for every run and reference controller, from the cache where it holds."""
    results = {}
    for set_name in sets:
        results.update(evaluate_set(runs, config, set_name, scenario_limit, reps, say, references))
    return results


def evaluate_set(
    runs, config: EnvConfig, set_name: str, scenario_limit, reps: int, say, references=REFERENCES
) -> dict:
    scenarios = scenarios_of(set_name)[:scenario_limit]
    ids = [s.id for s in scenarios]
    built = []  # the test MDP's params, settled once and only when a reference is evaluated

    def params():
        if not built:
            built.append(env_params_for(scenarios, config))
        return built[0]

    def heuristic():
        return evaluate(
            params(), RecoveryHeuristic(), (), [0], batched_params=False, label="heuristic", reps=reps
        )

    def ceiling():
        return evaluate_ceiling(params(), None, reps=reps)

    def open_loop(name):
        member = dict(FAMILY)[OPEN_LOOP[name]]
        return evaluate(
            params(), ScriptedManoeuvre(), member, [0], batched_params=False, label=name, reps=reps
        )

    ref_key = reference_key(config, ids, reps)
    computes = {"heuristic": heuristic, "ceiling": ceiling} | {
        name: lambda name=name: open_loop(name) for name in OPEN_LOOP
    }
    results = {
        (name, set_name): say.timed(
            f"{name} on {set_name}", evaluation_path(say.out_dir, name, set_name), ref_key, computes[name]
        )
        for name in references
    }
    for run in runs:
        path = evaluation_path(say.out_dir, run.name, set_name)
        key = run_key(run, ids, reps)
        results[run.name, set_name] = say.timed(
            f"{run.name} on {set_name}", path, key, lambda run=run: run.evaluate(scenarios, reps)
        )
    return results


class ProgressLog:
    """Progress lines on stderr, a bar over the report's steps (each evaluation, each section) on
    stderr when it is a terminal, and the evaluations each call computed or reused."""

    def __init__(self, out_dir: Path, enabled: bool):
        self.out_dir, self.enabled = out_dir, enabled
        self.evaluated: list[str] = []
        self.reused: list[str] = []
        self.progress = None  # a rich Progress while steps() runs

    def __call__(self, text: str) -> None:
        if self.progress is not None:
            self.progress.console.print(text, highlight=False, markup=False)  # above the bar
        elif self.enabled:
            print(text, file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def steps(self, total: int):
        """A bar over ``total`` calls of :meth:`step`; none where stderr is not a terminal (a log file,
        a test), which gets the lines alone."""
        if not (self.enabled and sys.stderr.isatty()):
            yield
            return
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        with Progress(*columns, console=Console(stderr=True), transient=True) as self.progress:
            self.task = self.progress.add_task("report", total=total)
            try:
                yield
            finally:
                self.progress = None

    @contextlib.contextmanager
    def step(self, what: str):
        """One step of the bar, named while it runs."""
        if self.progress is not None:
            self.progress.update(self.task, description=what)
        yield
        if self.progress is not None:
            self.progress.advance(self.task)

    def timed(self, what: str, path: Path, key: dict, compute) -> dict:
        t0 = time.perf_counter()
        with self.step(what):
            res, reused = cached(path, key, compute, self)
        (self.reused if reused else self.evaluated).append(path.name)
        self(f"{what}: {'cached' if reused else f'evaluated in {time.perf_counter() - t0:.1f} s'}")
        return res
