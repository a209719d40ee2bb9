"""The reference controllers on the validation pits of ``mudpit tune``: what a study's scores stand beside.

    python benchmarks/validation_references.py [RUN_DIR ...]

Prints S.R. and A.E.T. of the full-throttle straight climb, the recovery heuristic and the ceiling
(without the planner) on the 96 validation pits, in the default MDP's test form (no heading noise),
and each one's score as a study computes it (S.R. % - 0.01 A.E.T. s). Each RUN_DIR (a study's
``trials/NNNN``, or any run trained in the default MDP) is evaluated the way its trial was scored, and
its S.R. is split at the straight climb: on the validation pits the straight climb escapes, and on the
others (where a policy that drives straight escapes none).
"""

from __future__ import annotations

import sys

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.manoeuvres import FAMILY, ScriptedManoeuvre
from mudpit.env.config import EnvConfig
from mudpit.experiments.evaluation.evaluate import env_params_for, evaluate, evaluate_ceiling
from mudpit.experiments.evaluation.trained import RunDirectory, evaluate_trained
from mudpit.experiments.tuning.study import validation_score
from mudpit.experiments.tuning.validation import split_training_set


def beyond(result: dict, escaped: set[str]) -> str:
    """S.R. % on the pits in ``escaped`` and on the others, over every seed of ``result``."""
    inside = [e["success"] for e in result["episodes"] if e["scenario"] in escaped]
    other = [e["success"] for e in result["episodes"] if e["scenario"] not in escaped]
    pct = lambda xs: 100 * sum(xs) / len(xs)  # noqa: E731
    return f"{pct(inside):.1f} % of its {len(inside)} / {pct(other):.1f} % of the other {len(other)}"


def main(run_dirs: list[str]) -> None:
    _, validation = split_training_set()
    params = env_params_for(validation, EnvConfig())
    straight = dict(FAMILY)["straight-1.0"]
    results = {
        "straight climb": evaluate(params, ScriptedManoeuvre(), straight, [0], batched_params=False, reps=0),
        "recovery heuristic": evaluate(params, RecoveryHeuristic(), (), [0], batched_params=False, reps=0),
        "ceiling (no planner)": evaluate_ceiling(params, None, reps=0),
    }
    results |= {run: evaluate_trained(params, RunDirectory.read(run), reps=0) for run in run_dirs}
    escaped = {e["scenario"] for e in results["straight climb"]["episodes"] if e["success"]}
    for name, res in results.items():
        score, per_seed = validation_score(res)
        sr = ", ".join(f"{s['sr_pct']:.2f}" for s in per_seed)
        aet = ", ".join(f"{s['aet_s']:.2f}" for s in per_seed)
        print(f"{name}: S.R. {sr} %, A.E.T. {aet} s, score {score:.2f}")
        print(f"  on the straight climb's escapes / beyond them: {beyond(res, escaped)}")


if __name__ == "__main__":
    main(sys.argv[1:])
