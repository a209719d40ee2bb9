"""The reference controllers on the validation pits of ``mudpit tune``: what a study's scores stand beside.

    python benchmarks/validation_references.py

Prints S.R. and A.E.T. of the full-throttle straight climb, the recovery heuristic and the ceiling
(without the planner) on the 96 validation pits, in the default MDP's test form (no heading noise),
and each one's score as a study computes it (S.R. % - 0.01 A.E.T. s).
"""

from __future__ import annotations

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.manoeuvres import FAMILY, ScriptedManoeuvre
from mudpit.env.config import EnvConfig
from mudpit.experiments.evaluation.evaluate import env_params_for, evaluate, evaluate_ceiling
from mudpit.experiments.tuning.study import validation_score
from mudpit.experiments.tuning.validation import split_training_set


def main() -> None:
    _, validation = split_training_set()
    params = env_params_for(validation, EnvConfig())
    results = {
        "straight climb": evaluate(
            params, ScriptedManoeuvre(), dict(FAMILY)["straight-1.0"], [0], batched_params=False, reps=0
        ),
        "recovery heuristic": evaluate(params, RecoveryHeuristic(), (), [0], batched_params=False, reps=0),
        "ceiling (no planner)": evaluate_ceiling(params, None, reps=0),
    }
    for name, res in results.items():
        score, per_seed = validation_score(res)
        sr, aet = per_seed[0]["sr_pct"], per_seed[0]["aet_s"]
        print(f"{name}: S.R. {sr:.2f} %, A.E.T. {aet:.2f} s, score {score:.2f}")


if __name__ == "__main__":
    main()
