"""Where learned control beats the ceiling: trained policies against a calibration's ceiling, pit by pit.

    python benchmarks/learned_vs_ceiling.py --ceiling FIT_DIR/outcomes.json RUN_DIR [RUN_DIR ...] \
        [--out FILE.json] [--actions FILE.npz]

The ceiling is what the calibration's confirmation reached per pit (``mudpit calibrate``'s
``outcomes.json``: every manoeuvre, the heuristic and the planner). Each seed of each ``mudpit train``
run drives its mean action from the same settled starts (heading sample 0), in the default world (a
run trained in another is refused). A seed *beats* the ceiling on a pit where it escapes and the
ceiling does not, escapes more than 0.5 s earlier, or climbs more than 1 cm higher
(``calibration.fit.beats``). Prints per seed its S.R. per test set and the pits where it beats the
ceiling; ``--actions`` writes the action sequences of those episodes, so that the ceiling can replay
them (``agents.manoeuvres.RecordedActions``).
"""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.env.params import make_params
from mudpit.experiments.calibration.fit import beats, success_rates
from mudpit.experiments.evaluation.outcomes import ceiling_of, episode_outcomes, outcome_rows
from mudpit.experiments.evaluation.rollout import run_episodes
from mudpit.experiments.evaluation.trained import RunDirectory
from mudpit.experiments.store.files import atomic_write_bytes, atomic_write_text
from mudpit.terrain.scenarios import get_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="mudpit train run directories")
    ap.add_argument("--ceiling", type=Path, required=True, help="a calibration's outcomes.json")
    ap.add_argument("--out", type=Path, help="write the figures as JSON here")
    ap.add_argument("--actions", type=Path, help="write the beating episodes' actions here (.npz)")
    args = ap.parse_args()

    ceiling_rows = json.loads(args.ceiling.read_text())
    ids = list(ceiling_rows)
    ceiling = {sid: ceiling_of(per) for sid, per in ceiling_rows.items()}
    figures, recorded = {"ceiling": success_rates(ceiling_rows, None), "runs": {}}, {}
    print(f"ceiling S.R.: {figures['ceiling']}", flush=True)
    for run_dir in args.runs:
        trained = RunDirectory.read(run_dir)
        params = make_params([get_scenario(i) for i in ids], trained.env_config(), heading_samples=1)
        run = trained.load(params)
        for k, seed in enumerate(run.seeds):
            weights = jax.tree.map(lambda x, k=k: x[k], run.params)
            traj = run_episodes(params, run.policy, weights, jax.random.PRNGKey(seed), jnp.arange(len(ids)))
            outcomes = jax.tree.map(
                lambda x: x[None], episode_outcomes(traj, params.bank.depth, params.config.dt)
            )
            rows = {sid: per["learned"] for sid, per in outcome_rows(ids, ["learned"], outcomes).items()}
            won = [sid for sid in ids if beats(rows[sid], ceiling[sid])]
            label = f"{run_dir.name}/seed{seed}"
            rates = success_rates({sid: {"learned": r} for sid, r in rows.items()}, "learned")
            figures["runs"][label] = {"sr_pct": rates, "beats_ceiling": won, "outcomes": rows}
            actions = np.asarray(traj["action"])
            for sid in won:
                recorded[f"{label}|{sid}"] = actions[ids.index(sid)]
            print(f"{label}: S.R. {rates}; beats the ceiling on {len(won)} pits {won}", flush=True)
    if args.out:
        atomic_write_text(args.out, json.dumps(figures, indent=1) + "\n")
    if args.actions:
        buf = io.BytesIO()
        np.savez_compressed(buf, **recorded)
        atomic_write_bytes(args.actions, buf.getvalue())


if __name__ == "__main__":
    main()
