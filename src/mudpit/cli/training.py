"""Training: ``mudpit train``, ``mudpit export`` and ``mudpit reproduce``."""

from __future__ import annotations

# mudpit.options imports nothing: --help and a usage error answer without loading JAX
from mudpit.options import ALGORITHMS, TAMPO_VARIANTS


def _cmd_train(args) -> int:
    from mudpit.experiments.store.files import writable_directory

    writable_directory(args.out, "run directory (--out)")  # before JAX loads: a bad path fails at once
    from mudpit.agents.registry import make_algorithm
    from mudpit.env.config import EnvConfig
    from mudpit.env.functional import MudPitEnv, make_params
    from mudpit.env.pits import read_scenarios_csv
    from mudpit.experiments.training import train as training
    from mudpit.experiments.training.budget import parse_seeds, step_budget
    from mudpit.experiments.training.overrides import parse_overrides
    from mudpit.experiments.training.presets import apply_preset, read_preset

    # Every input is checked, and the directory locked, before the scenario bank is built (about a
    # minute for the training set).
    seeds = parse_seeds(args.seeds)
    algo_overrides, env_overrides = parse_overrides(args.overrides, args.algo, args.variant)
    if args.preset:
        algo_overrides, env_overrides = apply_preset(
            read_preset(args.preset, args.algo), algo_overrides, env_overrides
        )
    config = EnvConfig(**env_overrides)
    step_budget(args.episodes, config.t_max)
    env = MudPitEnv("train", config=config)
    algo = make_algorithm(args.algo, env, args.variant, **algo_overrides)
    pits = None
    if args.scenarios:
        pits = read_scenarios_csv(args.scenarios, config)
    with training.run_directory_lock(args.out):
        pit_list, source = (pits, args.scenarios) if pits else (env.scenarios, "the training set")
        print(f"building the scenario bank ({len(pit_list)} pits of {source})...", flush=True)
        env_params = env.default_params if pits is None else make_params(pits, config)
        result = training.train(algo, env_params, seeds, args.episodes, args.out, variant=args.variant)
    rate = result.final_success_rate
    success = f"{100 * rate:.1f} %" if rate == rate else "no episode finished"  # NaN: none to count
    print(
        f"{args.algo}/{args.variant}: {sum(result.episodes_per_seed):,} episodes "
        f"({', '.join(map(str, result.episodes_per_seed))} per seed), "
        f"{result.env_steps_per_seed:,} env steps per seed, {result.wall_s:.0f} s "
        f"({result.total_wall_s:.0f} s over every sitting); "
        f"success over the last 500 episodes {success}; log {result.log_path}"
    )
    return 0


def _cmd_reproduce(args) -> int:
    from mudpit.experiments.store.files import writable_directory

    if args.plan and args.quick:
        raise ValueError("give --quick or --plan FILE, not both")
    if args.estimate and args.no_estimate:
        raise ValueError("give --estimate (only the estimate) or --no-estimate (train without it), not both")
    if args.status and args.estimate:
        raise ValueError("give --status (what is done) or --estimate (what is left will take), not both")
    out = writable_directory(args.out)  # before JAX loads: a bad path fails at once
    from mudpit.experiments import reproduce

    plan = (
        reproduce.read_plan(args.plan)
        if args.plan
        else reproduce.quick_plan()
        if args.quick
        else reproduce.full_plan()
    )
    if args.estimate:
        reproduce.estimate_plan(plan, out)
        tuned, missing = reproduce.tuned_plan(plan)
        if missing:
            print(f"the tuned plan: no tuned preset ships yet for {', '.join(missing)} (docs/tuning.md); "
                  "until then it is the plan above")  # fmt: skip
        if tuned.trainings != plan.trainings:
            reproduce.estimate_plan(tuned)
        return 0
    if args.status:
        for row in reproduce.plan_status(plan, out):
            print(reproduce.status_line(row))
        return 0
    reproduce.reproduce(
        plan,
        out,
        estimate=not args.no_estimate,
        report=not args.no_report,
        ray=args.ray is not None,
        ray_address=args.ray or None,
        ray_num_cpus=args.ray_cpus,
    )
    return 0


def _cmd_export(args) -> int:
    from mudpit.experiments.training.budget import parse_seeds
    from mudpit.experiments.training.export import export_policy

    seeds = None if args.seeds == "all" else parse_seeds(args.seeds)
    out = export_policy(args.run, seeds, args.out, command=args.train_command, commit=args.commit)
    size = sum(f.stat().st_size for f in out.iterdir())
    shown = "every seed" if seeds is None else f"seed{'s' * (len(seeds) > 1)} {args.seeds}"
    print(f"wrote {out} ({size / 1e6:.2f} MB): {shown} of {' + '.join(args.run)}")
    return 0


def add_train(sub) -> None:
    train = sub.add_parser("train", help="train an agent on the training set (resumes from --out)")
    train.add_argument("--algo", required=True, choices=list(ALGORITHMS))
    train.add_argument("--variant", default="full", choices=list(TAMPO_VARIANTS), help="TAMPO ablation")
    train.add_argument("--seeds", default="0", help="seeds, e.g. 0-4 or 0,3 (default 0)")
    train.add_argument(
        "--episodes", type=int, default=10000, help="budget: episodes x T_max env steps per seed"
    )
    train.add_argument("--out", required=True, help="run directory (checkpoint, episodes.npz, tensorboard/)")
    train.add_argument(
        "--scenarios", help="train on the pits of a CSV (mu_base,b_m,depth[,a_m,noise_seed,id])"
    )
    train.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a field of the algorithm's config or of EnvConfig, e.g. actor_lr=1e-4 (repeatable)",
    )
    train.add_argument(
        "--preset",
        help="overrides kept under a name (tuned: a study's best trial, docs/tuning.md) or a preset file",
    )
    train.set_defaults(func=_cmd_train)


def add_reproduce(sub) -> None:
    reproduce = sub.add_parser("reproduce", help="every training of Section 4, then the report (resumable)")
    reproduce.add_argument("--out", required=True, help="output directory: runs/<name>/, plan.json, report/")
    reproduce.add_argument(
        "--quick", action="store_true", help="the same trainings on a small budget (minutes)"
    )
    reproduce.add_argument("--plan", help="a custom plan (JSON, the form OUT/plan.json records) instead")
    reproduce.add_argument("--no-report", action="store_true", help="train only; write no report")
    reproduce.add_argument(
        "--estimate",
        action="store_true",
        help="only predict the wall time of every training on this machine (a short measured run of each; "
        "OUT/estimate.json) and stop",
    )
    reproduce.add_argument(
        "--no-estimate", action="store_true", help="start training without measuring the estimate first"
    )
    reproduce.add_argument(
        "--status",
        action="store_true",
        help="only print each training's state, wall time against the estimate and training S.R., and stop",
    )
    ray_help = "each training as a Ray task: a local Ray, or the cluster at ADDRESS"
    reproduce.add_argument("--ray", nargs="?", const="", metavar="ADDRESS", help=ray_help)
    reproduce.add_argument(
        "--ray-cpus", type=float, default=1.0, help="CPUs Ray reserves per training (default 1)"
    )
    reproduce.set_defaults(func=_cmd_reproduce)


def add_export(sub) -> None:
    export = sub.add_parser(
        "export", help="seeds' inference parameters of a run, for evaluation and reports elsewhere"
    )
    export.add_argument(
        "--run",
        required=True,
        action="append",
        help="run directory of `mudpit train`; repeat it for one training split by seed over several runs "
        "(each a run directory or an export of one)",
    )
    export.add_argument(
        "--seeds", "--seed", default="0", help="seeds to export, e.g. 0, 0-4, 0,3 or all (default 0)"
    )
    export.add_argument("--out", required=True, help="directory to write (actor.msgpack, policy.json)")
    export.add_argument(
        "--train-command", help="the command that trained the run (default: its mudpit train)"
    )
    export.add_argument(
        "--commit", help="git commit it was trained at (default: the one its checkpoint records)"
    )
    export.set_defaults(func=_cmd_export)
