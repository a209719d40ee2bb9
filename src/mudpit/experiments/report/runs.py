"""The runs of a report: every trained policy under ``--runs``, one per directory, and their order."""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path

import jax
import numpy as np

from mudpit.agents import registry
from mudpit.env.config import EnvConfig
from mudpit.experiments.evaluation.evaluate import env_params_for
from mudpit.experiments.evaluation.trained import Export, RunDirectory, evaluate_trained, read_trained
from mudpit.experiments.training.overrides import config_overrides

#: The open-loop references: members of the scripted manoeuvre family
#: (:data:`mudpit.agents.manoeuvres.FAMILY`) that ignore the observation, at full throttle, by report
#: name. The straight climb is what a policy gets without learning anything; the steering oscillations
#: are the world's test of itself (a world in which weaving blindly escapes more pits than a learned
#: policy rewards dithering, docs/calibration.md, "Open-loop control"): 0.6 of the steering range every
#: 2 s is the weave that found the flaw, 1 every 8 s the best open-loop member on the interpolation set.
OPEN_LOOP = {
    "straight": "straight-1.0",
    "oscillation-0.6-2s": "osc-1.0-0.6/2s",
    "oscillation-1-8s": "osc-1.0-1/8s",
}
#: The reference controllers, whose evaluations the report caches under their names.
REFERENCES = ("heuristic", "ceiling", *OPEN_LOOP)


# ---- the runs ----------------------------------------------------------------------------------------------


@contextlib.contextmanager
def named(name: str):
    """Errors of a run's files name the run."""
    try:
        yield
    except ValueError as err:  # CheckpointError, ExportError and an unreadable log among them
        raise type(err)(f"run {name}: {err}") from None


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the report: a trained policy (a ``mudpit train`` directory, or an export of some of
    its seeds) under the name of its directory."""

    name: str
    trained: RunDirectory | Export

    def env_config(self) -> EnvConfig:
        """The MDP the run was trained in, without heading noise (its test MDP)."""
        with named(self.name):
            return self.trained.env_config()

    def evaluate(self, scenarios, reps: int) -> dict:
        """The result dict of every seed's mean-action policy on ``scenarios``, in the run's MDP."""
        with named(self.name):
            return evaluate_trained(env_params_for(scenarios, self.env_config()), self.trained, reps)

    def seed0_policy(self, env_params):
        """The seed-0 mean-action policy and its weights (the first seed where the run has no seed 0)."""
        with named(self.name):
            loaded = self.trained.load(env_params)
        index = loaded.seeds.index(0) if 0 in loaded.seeds else 0
        return loaded.policy, jax.tree.map(lambda x: x[index], loaded.params)

    def training_log(self) -> dict[str, np.ndarray] | None:
        """The per-episode log columns of :data:`mudpit.experiments.store.export.LOG_COLUMNS` (plain
        arrays, no pickles); None for an export that carries no log."""
        with named(self.name):
            return self.trained.training_log()

    def identity(self) -> dict:
        """What its evaluations depend on (:meth:`RunDirectory.identity`, :meth:`Export.identity`)."""
        return self.trained.identity()

    def overrides(self) -> dict[str, object]:
        """The ``mudpit train --set`` items that made the run from its algorithm's and variant's defaults
        ({} for a run at the defaults, and for a checkpoint that predates stored descriptions)."""
        description = self.trained.meta.get("run")
        if description is None:
            return {}
        trained = self.trained
        return config_overrides(trained.algorithm, trained.variant, description["config"], description["env"])


def read_run(path: Path) -> Run | None:
    """The run in directory ``path`` (a checkpoint wins over an export beside it), None if none."""
    with named(path.name):
        trained = read_trained(path)
    return None if trained is None else Run(path.name, trained)


def find_runs(runs_dir) -> list[Run]:
    """Every direct subdirectory of ``runs_dir`` that is a run or an export, sorted by name; ``runs_dir``
    alone when it is one."""
    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        raise ValueError(f"--runs {runs_dir} is not a directory")
    alone = read_run(runs_dir)
    found = [alone] if alone else [read_run(p) for p in sorted(runs_dir.iterdir()) if p.is_dir()]
    runs = [run for run in found if run is not None]
    for run in runs:
        if run.name in REFERENCES:
            raise ValueError(
                f"run directory {run.trained.path} is named like a reference controller, whose evaluations "
                f"the report caches under that name; rename it (reserved: {', '.join(REFERENCES)})"
            )
    return runs


def representatives(runs: list[Run]) -> dict[tuple[str, str], Run]:
    """Per (algorithm, variant) the run the figures and the verdict use: the fewest ``--set`` overrides
    of the defaults, then the most seeds, then the most steps."""
    best: dict[tuple[str, str], Run] = {}
    order = lambda r: (len(r.overrides()), -r.trained.n_seeds, -r.trained.env_steps, r.name)  # noqa: E731
    for run in sorted(runs, key=order):
        best.setdefault(trained_key(run), run)
    return best


def sensitivity_runs(runs: list[Run], chosen: dict[tuple[str, str], Run]) -> list[Run]:
    """The runs trained with other ``--set`` overrides than their (algorithm, variant)'s representative
    (another alpha_0, say), by name: they probe a setting, and have their own section."""
    return [r for r in runs if r.overrides() != chosen[trained_key(r)].overrides()]


_UNSET = object()


def trained_key(run: Run) -> tuple[str, str]:
    """(algorithm, variant): what a run trained, the key of the report's rows."""
    return run.trained.algorithm, run.trained.variant


def setting_of(run: Run, representative: Run) -> dict[str, object]:
    """The ``--set`` items in which ``run`` differs from its representative."""
    base, mine = representative.overrides(), run.overrides()
    return {k: v for k, v in mine.items() if base.get(k, _UNSET) != v} | {
        k: "default" for k in base if k not in mine
    }


def row_order() -> list[tuple[str, str]]:
    """(algorithm, variant) in the report's order: the paper's four, then TAMPO's ablations."""
    return registry.paper_rows()


def label_of(key: tuple[str, str]) -> str:
    return registry.label_of(*key)
