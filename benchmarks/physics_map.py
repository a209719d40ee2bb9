"""Did a change move the physics? The straight-climb map and the fit members' ceiling, saved and compared.

    python benchmarks/physics_map.py --out map.json [--dt 0.01]      # in each tree (a worktree of the
    python benchmarks/physics_map.py --compare before.json after.json  # commit before, and this one)

The map is the straight full-throttle climb on all 954 scenarios (train, interp, extrap) and the
ceiling of the fit members (:data:`mudpit.experiments.calibration.fit.FIT_MEMBERS`) on the 60 Tables
7-8 cells (``calibrate.straight_and_ceiling``, which ``calibrate.convergence`` compares between a
sub-step and its half). The
comparison prints how many escapes flip (and which way), how far the peaks and escape times move,
and the ceiling's RMS change. ``--dt`` sets the physics sub-step (seconds).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mudpit.experiments.calibration.calibrate import straight_and_ceiling
from mudpit.experiments.store.files import atomic_write_text
from mudpit.vehicle.presets import DEFAULT_VEHICLE


def physics_map(dt: float) -> dict:
    t0 = time.perf_counter()
    straight, ceiling = straight_and_ceiling(DEFAULT_VEHICLE.replace(physics_dt_s=dt))
    return {
        "physics_dt_s": dt,
        "wall_s": round(time.perf_counter() - t0, 1),
        "straight": {str(k): v["straight-1.0"] for k, v in straight.items()},
        "ceiling": {str(k): v for k, v in ceiling.items()},
    }


def compare(before: dict, after: dict) -> None:
    a, b = before["straight"], after["straight"]
    lost = [k for k in a if a[k]["escaped"] and not b[k]["escaped"]]
    won = [k for k in a if b[k]["escaped"] and not a[k]["escaped"]]
    peak = np.array([b[k]["peak_climb_m"] - a[k]["peak_climb_m"] for k in a])
    both = [k for k in a if a[k]["escaped"] and b[k]["escaped"]]
    times = np.array([b[k]["escape_time_s"] - a[k]["escape_time_s"] for k in both])
    ceiling = np.array(
        [
            after["ceiling"][k]["peak_climb_m"] - before["ceiling"][k]["peak_climb_m"]
            for k in before["ceiling"]
        ]
    )
    flips = len(lost) + len(won)
    print(f"straight climb: {flips} of {len(a)} outcomes flip ({len(lost)} escapes lost, {len(won)} won)")
    largest = np.abs(peak).max()
    print(f"  peaks: {int((peak != 0).sum())} differ, mean {peak.mean():+.4f} m, largest {largest:.4f} m")
    if both:
        worst = np.abs(times).max()
        print(f"  escape times where both escape: mean change {times.mean():+.3f} s, largest {worst:.2f} s")
    rms = np.sqrt(np.mean(ceiling**2))
    print(f"ceiling: {int((ceiling != 0).sum())} of {len(ceiling)} cells move, RMS {rms:.4f} m")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write this tree's map here (JSON)")
    parser.add_argument("--dt", type=float, default=DEFAULT_VEHICLE.physics_dt_s, help="physics sub-step (s)")
    parser.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"), help="compare two saved maps")
    args = parser.parse_args()
    if args.compare:
        before, after = (json.load(open(path)) for path in args.compare)
        compare(before, after)
    elif args.out:
        atomic_write_text(args.out, json.dumps(physics_map(args.dt), indent=1, default=float))
        print(f"wrote {args.out}")
    else:
        parser.error("give --out FILE or --compare BEFORE AFTER")


if __name__ == "__main__":
    main()
