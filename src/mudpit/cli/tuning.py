"""Tuning: ``mudpit tune`` (mudpit.experiments.tuning.study)."""

from __future__ import annotations

import dataclasses
import os

from mudpit.options import ALGORITHMS, TAMPO_VARIANTS

#: The reproduction's seeds (``mudpit reproduce``): a study never tunes on them.
REPRODUCTION_SEEDS = frozenset(range(5))


def _cmd_tune(args) -> int:
    from mudpit.experiments.store.files import writable_directory

    out = writable_directory(args.out, "study directory (--out)")  # before JAX loads
    from mudpit.agents.registry import default_config
    from mudpit.env.config import EnvConfig
    from mudpit.experiments.training.budget import check_episodes, parse_seeds
    from mudpit.experiments.training.overrides import parse_overrides
    from mudpit.experiments.training.presets import apply_preset, read_preset
    from mudpit.experiments.tuning import spaces, study

    seeds = parse_seeds(args.seeds)
    if REPRODUCTION_SEEDS & set(seeds):
        raise ValueError(
            f"--seeds {args.seeds}: seeds 0-4 are the reproduction's; tune on others (default 100,101)"
        )
    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    check_episodes(args.episodes)
    algo_fixed, env_fixed = parse_overrides(args.overrides, args.algo, args.variant)
    from_preset = set()
    if args.preset:  # fixed as --set items are, and no longer searched
        preset = read_preset(args.preset, args.algo)
        algo_fixed, env_fixed = apply_preset(preset, algo_fixed, env_fixed)
        from_preset = set(preset.get("overrides", {}))
    # checked here, by the configs' own rules, so that a bad value is one line from this process and not
    # one from each of the --jobs workers
    EnvConfig.from_dict({**EnvConfig().to_dict(), **env_fixed})
    dataclasses.replace(default_config(args.algo, args.variant), **algo_fixed)
    fixed = {"algo": algo_fixed, "env": env_fixed}
    if args.space:
        space = spaces.read_space(args.space, args.algo, args.variant, algo_fixed)
    else:
        space = tuple(p for p in spaces.space_of(args.algo) if not spaces.fixed_by(p.name, from_preset))
        clash = sorted(p.name for p in space if spaces.fixed_by(p.name, algo_fixed))
        if clash:
            raise ValueError(
                f"--set {', '.join(clash)}: searched by the study's space; fix them with --space FILE"
            )
        spaces.as_printed_params(args.algo, args.variant, space, algo_fixed)
    spec = study.StudySpec(args.algo, args.variant, args.episodes, seeds, fixed, space, not args.no_prune)
    storage = args.storage or study.default_storage(out)
    if args.summary:
        from mudpit.experiments.tuning.summary import write_summary

        written = write_summary(spec, storage, out)
        print(f"wrote {', '.join(str(p) for p in written)}")
        return 0
    study.open_study(spec, storage)  # created, or checked to be this one, before any worker starts
    if args.jobs > 1:
        return study.run_workers(args.argv, args.jobs)
    worker = study.Worker(spec, out, storage, args.trials)
    ran = worker.run()
    print(f"{spec.name}: this worker ran {ran} trials; the study is in {storage}")
    return 0


def add_tune(sub) -> None:
    tune = sub.add_parser(
        "tune", help="an Optuna study of an algorithm's unprinted choices on the validation pits (resumable)"
    )
    tune.add_argument("--algo", required=True, choices=list(ALGORITHMS))
    tune.add_argument("--variant", default="full", choices=list(TAMPO_VARIANTS), help="TAMPO ablation")
    tune.add_argument("--trials", type=int, default=20, help="trials the study ends with (default 20)")
    tune.add_argument(
        "--episodes", type=int, default=1000, help="each trial's budget per seed (default 1000)"
    )
    tune.add_argument("--seeds", default="100,101", help="each trial's seeds, never 0-4 (default 100,101)")
    tune.add_argument("--out", required=True, help="study directory: study.db, trials/NNNN/, summary")
    tune.add_argument("--storage", help="an Optuna RDB URL to share among workers (default sqlite in --out)")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    tune.add_argument(
        "--jobs",
        type=int,
        default=cores,
        help=f"worker processes, one core each (default {cores}, the cores)",
    )
    tune.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="fix a config field for every trial, as mudpit train --set (repeatable)",
    )
    tune.add_argument(
        "--preset",
        help="fix a preset's fields for every trial (as mudpit train --preset) and search the rest of the "
        "space; with --trials 1, the preset's score on the validation pits",
    )
    tune.add_argument("--space", help="a search space JSON file in place of the algorithm's own")
    tune.add_argument("--no-prune", action="store_true", help="train every trial to its whole budget")
    tune.add_argument(
        "--summary", action="store_true", help="only write the study's table, importances and plot, and stop"
    )
    tune.set_defaults(func=_cmd_tune)
