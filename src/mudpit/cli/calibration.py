"""The calibration: ``mudpit calibrate``."""

from __future__ import annotations

# mudpit.options imports nothing: --help and a usage error answer without loading JAX
from mudpit.options import START_POSES


def _knob_value(item: str) -> tuple[str, float]:
    """``path=value`` of ``calibrate --start``; the knob name and range are checked by the fit."""
    path, sep, value = item.partition("=")
    try:
        return path.strip(), float(value) if sep else float("nan")
    except ValueError:
        raise ValueError(f"calibrate --start: {item!r} is not KNOB=NUMBER") from None


def _cmd_calibrate(args) -> int:
    from mudpit.experiments.store.files import writable_directory

    start = dict(_knob_value(item) for item in args.start.split(",")) if args.start else None
    out = writable_directory(args.out)  # before JAX loads: a bad path fails at once
    import json

    from mudpit.experiments.calibration.calibrate import calibrate

    fit = calibrate(
        out,
        args.budget,
        seed=args.seed,
        planner=not args.no_planner,
        batch=args.batch,
        workers=args.workers,
        poses=args.poses.split(","),
        start=start,
    )
    if args.json:
        print(json.dumps(fit, indent=1))
    else:
        for k in fit["knobs"]:
            lo, hi = k["range"]
            print(f"{k['path']:32s} fitted {k['fitted']:.4g}  literature {k['literature']:.4g}  [{lo}, {hi}]")
        print(f"start pose: {fit['start_pose']}  (best loss per pose: {fit['best_loss_per_start_pose']})")
        print(f"ceiling climb-height RMS over the 60 cells: {fit['ceiling_rms_m']:.3f} m (target <= 0.06)")
        for b in fit["boundaries"]:
            print(f"  deepest escape b {b['b_m']} mu {b['mu_base']}: paper {b['paper_m']} ours {b['ours_m']}")
        for name, sr in fit.get("success_rate_pct", {}).items():
            print(f"  S.R. {name}: {sr}")
        print(f"wrote {args.out}/fit.json, residuals.csv, boundaries.csv, figures")
    return 0


def add_calibrate(sub) -> None:
    calibrate = sub.add_parser(
        "calibrate", help="fit the bounded physical knobs to the paper's Tables 7-8 climbs"
    )
    calibrate.add_argument(
        "--out", required=True, help="output directory (rerun with the same one to resume)"
    )
    calibrate.add_argument(
        "--budget", type=int, default=24, help="trials (simulated parameter points), default 24"
    )
    calibrate.add_argument("--seed", type=int, default=0, help="seed of the optimiser (default 0)")
    calibrate.add_argument(
        "--no-planner",
        action="store_true",
        help="leave out the planner (by default it runs on every fit cell no fit member escapes)",
    )
    calibrate.add_argument(
        "--batch", type=int, help="trials per compiled call (default: the CMA-ES population, 6)"
    )
    calibrate.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes for the confirmation at the fitted point (default 1)",
    )
    calibrate.add_argument(
        "--poses",
        default=",".join(START_POSES),
        help=f"comma list of start poses to fit (default all: {','.join(START_POSES)})",
    )
    calibrate.add_argument(
        "--start",
        help="knob values to start the search from, e.g. soil.bottom_moduli_ratio=0.5 (default: literature)",
    )
    calibrate.add_argument("--json", action="store_true", help="print fit.json instead of a table")
    calibrate.set_defaults(func=_cmd_calibrate)
