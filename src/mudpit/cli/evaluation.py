"""Evaluation: ``mudpit run``, ``evaluate``, ``rollout``, ``view`` and ``report``."""

from __future__ import annotations

import sys
from pathlib import Path

from mudpit.cli.common import phases, positive_int, print_rows
from mudpit.options import BOOTSTRAP_REPS, CAMERAS, REFERENCE_POLICIES, ROLLOUT_POLICIES, SET_NAMES

# mudpit.options imports nothing: --help and a usage error answer without loading JAX
from mudpit.text import number


def _cmd_run(args) -> int:
    """The main job: the reproduction report of the TAMPO policy shipped with mudpit (a one-seed run)
    under OUT/report/, with it on the interpolation and extrapolation sets beside the recovery heuristic
    and the paper's Table 6, and both through the three typical pits of Section 4.5.1, printed."""
    import time

    from mudpit.experiments.store.files import writable_directory

    t0 = time.perf_counter()
    out = writable_directory(args.out)  # before JAX loads: a bad path fails at once
    report_dir = out / "report"
    import json

    from mudpit.experiments import report
    from mudpit.experiments.checks.terrain_figures import adhesion_maps, pit_surface
    from mudpit.experiments.store.export import SHIPPED_POLICY, read_description
    from mudpit.tables import PAPER_TABLE6
    from mudpit.terrain.scenarios import TYPICAL_SCENARIOS, get_scenario

    trained = read_description()["trained"]
    print(f"the shipped TAMPO policy: {trained['command']} (commit {trained['commit'][:12]})", flush=True)
    path = report.write_report(
        SHIPPED_POLICY, report_dir, ceiling=args.ceiling, scenario_limit=args.scenario_limit
    )
    controllers = {"TAMPO (shipped, seed 0)": SHIPPED_POLICY.name, "recovery heuristic": "heuristic"}
    rows = []
    for set_name in report.EVAL_SETS:
        for label, name in controllers.items():
            s = json.loads(report.evaluation_path(report_dir, name, set_name).read_text())["per_seed"][0]
            rows.append({"set": set_name, "controller": label, "S.R. %": number(s["sr_pct"]),
                         "A.E.T. s": number(s["aet_s"]), "A.C.R.": number(s["acr"], ".1f")})  # fmt: skip
        paper = PAPER_TABLE6[("TAMPO", set_name)]
        rows.append({"set": set_name, "controller": "TAMPO, paper (Table 6)", "S.R. %": number(paper.sr_pct),
                     "A.E.T. s": number(paper.aet_s), "A.C.R.": number(paper.acr, ".1f")})  # fmt: skip
    print_rows("The shipped TAMPO policy on the test sets (A.C.R.: each MDP's own reward scale)", rows)
    typical = {label: json.loads(report.typical_path(report_dir, name).read_text())["metrics"]
               for label, name in controllers.items()}  # fmt: skip
    rows = []
    for pit, sid in TYPICAL_SCENARIOS.items():
        s = get_scenario(sid)
        adhesion_maps(s, out / sid / "adhesion.png")
        pit_surface(s, out / sid / "pit.png")
        for label, metrics in typical.items():
            m = metrics[pit]
            rows.append(
                {
                    "pit": f"{pit} ({sid})",
                    "controller": label,
                    "escaped": "yes" if m["success"] else "no",
                    "escape time s": number(m["escape_time_s"]),
                    "peak climb m": number(m["peak_climb_m"], ".3f"),
                    "depth m": s.depth,
                }
            )
    print_rows("The paper's three typical pits (Section 4.5.1)", rows)
    wall = time.perf_counter() - t0
    print(f"report: {path} and {path.with_suffix('.html')} ({wall:.0f} s); its figures, evaluations and")
    print(f"typical-pit trajectories under {report_dir}/, pit figures under {out}/<scenario>/")
    return 0


def _cmd_rollout(args) -> int:
    from mudpit.experiments.store.files import writable_directory

    out = writable_directory(args.out)  # before JAX loads: a bad path fails at once
    import json

    from mudpit.experiments.evaluation.rollout import rollout

    result = rollout(args.policy, args.scenario, out, seed=args.seed)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(
            f"{result['policy']} on {result['scenario']}: {result['outcome']} after {result['steps']} steps, "
            f"return {result['return']:.1f}, highest climb {result['max_climb_height_m']:.2f} m"
        )
        for f in result["files"]:
            print(f"wrote {f}")
    return 0


def _cmd_view(args) -> int:
    from mudpit.experiments.store.files import writable_file

    if args.out is None and args.video is None:
        raise ValueError("give --out FILE.html, --video FILE.mp4|.gif or both")
    from mudpit.experiments.viewer import page as viewer

    # what would refuse the video is asked first, so that a refusal leaves no page behind either
    if args.video is not None:
        viewer.video_settings(args.video, args.camera, args.fps, args.size)
        writable_file(args.video, "video file")
        try:
            viewer.chromium_paths()
        except RuntimeError as err:  # no browser to render with: the message names what to install
            raise ValueError(str(err)) from None
    if args.out is not None:
        writable_file(args.out, "replay page")
        print(f"wrote {viewer.write_html(args.trajectories, args.out)}")
    if args.video is not None:
        try:
            video = viewer.write_video(args.trajectories, args.video, args.camera, args.fps, args.size)
            print(f"wrote {video}")
        except RuntimeError as err:  # the page failed in the browser
            print(f"mudpit: error: {err}", file=sys.stderr)
            return 1
    return 0


def _cmd_evaluate(args) -> int:
    from mudpit.experiments.store.files import atomic_write_text, writable_file

    if args.out:
        writable_file(args.out)  # before JAX loads: a bad path fails at once
    import json

    from mudpit.env.config import EnvConfig
    from mudpit.experiments.evaluation import evaluate as evaluation
    from mudpit.experiments.evaluation.outcomes import CEILING_PLANNER
    from mudpit.experiments.evaluation.trained import Export, evaluate_trained, read_trained
    from mudpit.experiments.store import checkpoint
    from mudpit.experiments.store.export import DESCRIPTION_FILE, SHIPPED_POLICY
    from mudpit.experiments.training.budget import parse_seeds

    if args.run is not None and args.policy is not None:
        raise ValueError("give --run (a trained policy) or --policy (a reference controller), not both")
    if args.seeds is not None and args.policy != "random":
        raise ValueError("--seeds sets the seeds of --policy random; a run is evaluated on all its seeds")
    if args.planner and args.policy != "ceiling":
        raise ValueError("--planner adds the CEM planner to --policy ceiling; it has no effect otherwise")
    # what is evaluated: a trained policy (--run's, or the shipped one without --run), or a reference
    trained = Export.read(SHIPPED_POLICY) if args.run is None and args.policy is None else None
    if args.run is not None:
        trained = read_trained(args.run)
        if trained is None:
            raise ValueError(
                f"--run {args.run} is not a `mudpit train` run directory (no {checkpoint.METADATA}) or a "
                f"`mudpit export` one (no {DESCRIPTION_FILE}); leave --run out to evaluate the "
                "policy shipped with mudpit"
            )
    config = trained.env_config() if trained is not None else EnvConfig()
    scenarios = evaluation.scenarios_of(args.set, args.scenarios, config)
    pits = f"{len(scenarios)} pits"
    with phases(2) as phase:
        with phase(f"building the bank of {pits}"):
            env_params = evaluation.env_params_for(scenarios, config)
        with phase(f"compiling and running the episodes on {pits}"):
            if trained is not None:
                res = evaluate_trained(env_params, trained, reps=args.reps)
            elif args.policy == "ceiling":
                planner = CEILING_PLANNER if args.planner else None
                res = evaluation.evaluate_ceiling(env_params, planner, reps=args.reps)
            else:
                # the heuristic is deterministic: one seed
                seeds = parse_seeds(args.seeds or "0-4") if args.policy == "random" else (0,)
                policy = evaluation.reference_policy(args.policy)
                res = evaluation.evaluate(
                    env_params, policy, (), seeds, batched_params=False, label=args.policy, reps=args.reps
                )
    if args.out:
        atomic_write_text(args.out, json.dumps(res, indent=1))
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    rows = [
        {"seed": p["seed"], "S.R. %": number(p["sr_pct"]), "A.E.T. s": number(p["aet_s"]),
         "A.C.R.": number(p["acr"], ".1f"),
         **{f"S.R. {t} %": number(v) for t, v in p["sr_by_tier_pct"].items()}}
        for p in res["per_seed"]
    ]  # fmt: skip
    agg = res["aggregate"]
    pm = lambda a, spec=".2f": f"{number(a['mean'], spec)} +- {number(a['std'], spec)}"  # noqa: E731
    rows.append(
        {"seed": "mean +- std", "S.R. %": pm(agg["sr_pct"]), "A.E.T. s": pm(agg["aet_s"]),
         "A.C.R.": pm(agg["acr"], ".1f"), **{f"S.R. {t} %": pm(a) for t, a in agg["sr_by_tier_pct"].items()}}
    )  # fmt: skip
    print_rows(
        f"{res['policy']} on {res['set']} ({len(res['scenarios'])} scenarios, {res['wall_s']} s)", rows
    )
    for score, est in (res["intervals"] or {}).items():
        if any(lo is None for lo, _, _ in est.values()):  # one seed: every resample is that seed itself
            print(f"{score}: " + ", ".join(f"{k} {v[1]}" for k, v in est.items()) + " (95 % CI: n/a, 1 seed)")
            continue
        print(f"{score}: " + ", ".join(f"{k} {v[1]} [{v[0]}, {v[2]}]" for k, v in est.items()) + " (95 % CI)")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def _cmd_report(args) -> int:
    from mudpit.experiments.store.files import writable_directory

    out = writable_directory(args.out)  # before JAX loads: a bad path fails at once
    from mudpit.experiments.report import write_report

    limit = args.scenario_limit
    path = write_report(
        Path(args.runs),
        out,
        reps=args.reps,
        sets=args.sets,
        scenario_limit=limit,
        ceiling=not args.no_ceiling,
    )
    print(f"wrote {path} and {path.with_suffix('.html')}")
    return 0


def add_run(sub) -> None:
    run = sub.add_parser("run", help="the main job on its embedded default")
    run.add_argument("--out", default="results/run", help="output directory (default: results/run)")
    run.add_argument(
        "--ceiling",
        action="store_true",
        help="the report adds the ceiling and the open-loop references (longer)",
    )
    run.add_argument("--scenario-limit", type=positive_int, help="only the first N pits of each set (quick)")
    run.set_defaults(func=_cmd_run)


def add_rollout(sub) -> None:
    rollout = sub.add_parser(
        "rollout", help="one episode of a policy: trajectory and Figs. 21-23 style plots"
    )
    rollout.add_argument("--policy", required=True, choices=ROLLOUT_POLICIES)
    rollout.add_argument("--scenario", required=True, help="scenario id, e.g. train-mu0.70-b5.0-d0.16")
    rollout.add_argument("--out", required=True, help="output directory")
    rollout.add_argument("--seed", type=int, default=0, help="seed of the policy's randomness (default 0)")
    rollout.add_argument("--json", action="store_true", help="print the summary as JSON")
    rollout.set_defaults(func=_cmd_rollout)


def add_view(sub) -> None:
    view = sub.add_parser(
        "view", help="3-D replay of trajectory files: a self-contained HTML page, or a video"
    )
    view.add_argument("trajectories", nargs="+", help="trajectory.npz files of one pit (from mudpit rollout)")
    view.add_argument("--out", help="replay page to write (.html)")
    view.add_argument("--video", help="video to write (.mp4 or .gif; needs Chromium and chromedriver)")
    view.add_argument("--camera", default="iso", choices=CAMERAS, help="video camera (default iso)")
    view.add_argument("--fps", type=float, default=10.0, help="video frames per second (10 = real time)")
    view.add_argument("--size", help="video WIDTHxHEIGHT (default 1280x720 for MP4, 640x360 for GIF)")
    view.set_defaults(func=_cmd_view)


def add_evaluate(sub) -> None:
    evaluate = sub.add_parser(
        "evaluate", help="S.R., A.E.T., A.C.R. and more of every seed on a scenario set"
    )
    evaluate.add_argument(
        "--run",
        help="run directory of `mudpit train` (its mean-action policy, every seed) or of `mudpit export` "
        "(its one seed); default: the TAMPO policy shipped with mudpit",
    )
    evaluate.add_argument(
        "--policy", choices=REFERENCE_POLICIES, help="a reference controller instead of --run"
    )
    where = evaluate.add_mutually_exclusive_group(required=True)
    where.add_argument("--set", choices=SET_NAMES, help="a scenario set of the paper")
    where.add_argument("--scenarios", help="CSV of pits: mu_base, b_m, depth [, a_m, noise_seed, id]")
    evaluate.add_argument("--seeds", help="seeds of --policy random (default 0-4)")
    evaluate.add_argument(
        "--planner", action="store_true", help="the ceiling includes the CEM planner (slow)"
    )
    evaluate.add_argument(
        "--reps", type=int, default=BOOTSTRAP_REPS, help="bootstrap replications (0: no CIs)"
    )
    evaluate.add_argument("--json", action="store_true", help="print the result as JSON")
    evaluate.add_argument("--out", help="also write the result to this JSON file")
    evaluate.set_defaults(func=_cmd_evaluate)


def add_report(sub) -> None:
    report = sub.add_parser(
        "report", help="evaluate every run under --runs and write the reproduction report"
    )
    report.add_argument("--runs", required=True, help="directory of `mudpit train` runs and exports (or one)")
    report.add_argument(
        "--out", required=True, help="report directory (its eval/ cache is reused on a rerun)"
    )
    report.add_argument(
        "--reps", type=int, default=BOOTSTRAP_REPS, help="bootstrap replications (default 2000)"
    )
    report.add_argument("--sets", nargs="+", default=["interp", "extrap"], choices=["interp", "extrap"])
    report.add_argument(
        "--scenario-limit", type=positive_int, help="only the first N pits of each set (quick)"
    )
    report.add_argument(
        "--no-ceiling", action="store_true", help="leave the ceiling and the open-loop references out"
    )
    report.set_defaults(func=_cmd_report)
