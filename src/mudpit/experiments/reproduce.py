"""The paper's whole Section 4 in one command: every training of the protocol, then the report.

``mudpit reproduce [--quick] --out DIR [--ray [ADDRESS]] [--estimate | --no-estimate]``

* **The plan** is data (:class:`Plan`, one :class:`Training` per run): the four algorithms with seeds
  0-4, the four TAMPO ablations with seeds 0-2 and TAMPO's sensitivity runs with seeds 0-2
  (:data:`SENSITIVITY`: alpha_0 and clip_eps either side of their defaults), all at the paper's
  10,000-episode budget (:func:`full_plan`), or the eight trainings of the algorithms and ablations on a
  small budget (:func:`quick_plan`: 2 seeds per algorithm, 1 per ablation, 300 episodes), which trains
  for real in minutes.
* **Layout.** ``DIR/runs/<name>/`` is exactly what ``mudpit train --algo A [--variant V] --seeds S
  --episodes E --out DIR/runs/<name>`` makes (:meth:`Training.command` prints it), so a user may run
  any single training by hand and reproduce takes it as done. ``DIR/plan.json`` records the plan and
  ``DIR/report/`` receives the report (:func:`mudpit.experiments.report.write_report`).
* **Resumable.** A training whose checkpoint has reached its budget is skipped (a line says so), an
  unfinished one resumes from its checkpoint (:func:`~mudpit.experiments.training.train.train`), a missing one
  starts. A run directory holding another training (algorithm, variant, config, seeds or budget), or a
  ``DIR`` started with another plan (``--quick`` into a full one), is refused before anything runs,
  with a message naming it and what to do. Kill the command at any moment and run it again.
* **Ray** (``--ray``, the ``mudpit[ray]`` extra): every unfinished training becomes one Ray task of
  ``num_cpus`` CPUs (default 1), on a local Ray started for the command or on the cluster at
  ``ADDRESS``. The tasks write into ``DIR`` themselves, so on a cluster ``DIR`` must be on a
  filesystem every node mounts at the same path (workers on one machine share it anyway).

* **The estimate** (``--estimate``, and printed before training unless ``--no-estimate``): each
  training still to do is compiled and timed for two iterations and scaled to its remaining
  iterations (:func:`estimate_plan`); written to ``DIR/estimate.json``.
* **The status** (``--status``, :func:`plan_status`): per training its state, iterations, wall time
  over every sitting beside the estimate, and each seed's training S.R. over its last 500 episodes;
  nothing is trained.

The plan's cost (the quick one in minutes, the full one some 7-11 h on a 2-core CPU: run it
resumably, in parts, or on a cluster with ``--ray``) is in docs/benchmarks.md.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import json
import math
import os
import shlex
from dataclasses import dataclass
from pathlib import Path

from mudpit.agents import registry
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.files import atomic_write_text

PLAN_FILE = "plan.json"
PLAN_FORMAT = 1
#: The paper's training budget per seed (Section 4.1: 10,000 episodes).
PAPER_EPISODES = 10_000
#: TAMPO's sensitivity runs (``--set KEY=VALUE``, 3 seeds each): the verdict rests on one setting of a
#: temperature the paper tuned in another world, so its start alpha_0 (Table 5's 0.2 between them) and
#: the trust region's clip_eps (our 0.2 between them) are trained either side; the defaults are the
#: plan's own ``tampo`` run.
SENSITIVITY = (("alpha_0", 0.05), ("alpha_0", 0.8), ("clip_eps", 0.1), ("clip_eps", 0.3))
#: One study of ``mudpit tune`` (docs/tuning.md): trials, each of this budget on this many seeds.
STUDY_TRIALS, STUDY_EPISODES, STUDY_SEEDS = 20, 1000, 2
#: The quick plan's budget: 300 x T_max = 76,800 environment steps per seed, enough for the
#: off-policy learners to pass their 5,000 random warm-up transitions and learn for ~70,000 more.
QUICK_EPISODES = 300


class ReproduceError(ValueError):
    """A run directory or plan that does not fit this reproduce; the message says what to do."""


@dataclass(frozen=True)
class Training:
    """One training of the plan: ``mudpit train --algo algo --variant variant --seeds seeds
    --episodes episodes --out DIR/runs/name``.

    The last four fields shrink the run below what the command line offers (tests and experiments with
    a custom ``--plan``); left at their defaults the run is exactly the command's."""

    name: str
    algo: str
    variant: str
    seeds: tuple[int, ...]
    episodes: int
    scenario_ids: tuple[str, ...] = ()  # () = the whole training set
    t_max: int | None = None  # None = EnvConfig's (the paper's 256 steps)
    config: tuple[tuple[str, float | int | bool], ...] = ()  # algorithm config overrides
    chunk_iterations: int | None = None  # None = train's ~65,536 steps per chunk

    def __post_init__(self):
        from mudpit.experiments.training.budget import check_episodes, check_seeds

        if not self.name or "/" in self.name or self.name.startswith("."):
            raise ReproduceError(f"training name {self.name!r} must be a plain directory name")
        try:  # the checks of `mudpit train`'s own arguments
            registry.check_choice(self.algo, self.variant)
            check_seeds(self.seeds)
            check_episodes(self.episodes)
        except ValueError as err:
            raise ReproduceError(f"training {self.name}: {err}") from None

    @property
    def is_command_line(self) -> bool:
        """True when ``mudpit train`` makes exactly this run (its config overrides as ``--set``; no
        test-only shrinking)."""
        return not (self.scenario_ids or self.t_max or self.chunk_iterations)

    def command(self, runs_dir: Path) -> str:
        seeds = ",".join(map(str, self.seeds))
        variant = f" --variant {self.variant}" if self.variant != "full" else ""
        out = shlex.quote(str(Path(runs_dir) / self.name))
        budget = f"--seeds {seeds} --episodes {self.episodes}"
        sets = "".join(f" --set {k}={v}" for k, v in self.config)
        return f"mudpit train --algo {self.algo}{variant} {budget}{sets} --out {out}"

    def to_dict(self) -> dict:
        return {k: list(map(list, v)) if k == "config" else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> Training:
        fields = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict) or set(data) - fields:
            raise ReproduceError(f"a training must be an object with keys {sorted(fields)}, got {data!r}")
        data = dict(data)
        for key in ("seeds", "scenario_ids"):
            if key in data:
                data[key] = tuple(data[key])
        if "config" in data:
            data["config"] = tuple((str(k), v) for k, v in data["config"])
        return cls(**data)


@dataclass(frozen=True)
class Plan:
    name: str  # "full", "quick" or a custom plan's own name
    trainings: tuple[Training, ...]

    def __post_init__(self):
        names = [t.name for t in self.trainings]
        if not names or len(set(names)) != len(names):
            raise ReproduceError(f"plan {self.name!r} needs trainings with distinct names, got {names}")

    def to_dict(self) -> dict:
        return {"format": PLAN_FORMAT, "name": self.name, "trainings": [t.to_dict() for t in self.trainings]}

    @classmethod
    def from_dict(cls, data: dict) -> Plan:
        if not isinstance(data, dict) or data.get("format") != PLAN_FORMAT or "trainings" not in data:
            raise ReproduceError(f"not a mudpit plan of format {PLAN_FORMAT} (keys format, name, trainings)")
        return cls(str(data.get("name", "custom")), tuple(Training.from_dict(t) for t in data["trainings"]))


def _plan(
    name: str, algo_seeds: tuple[int, ...], ablation_seeds: tuple[int, ...], episodes: int, sensitivity=()
) -> Plan:
    algorithms = [Training(a, a, "full", algo_seeds, episodes) for a in registry.PAPER_ALGORITHMS]
    ablations = [Training(f"tampo-{v}", "tampo", v, ablation_seeds, episodes) for v in registry.ablations()]
    probes = [
        Training(f"tampo-{key}-{value:g}", "tampo", "full", ablation_seeds, episodes, config=((key, value),))
        for key, value in sensitivity
    ]
    return Plan(name, tuple(algorithms + ablations + probes))


def full_plan() -> Plan:
    """Section 4: TAMPO, SAC, PPO, DDPG with 5 seeds, the four ablations with 3 and TAMPO's sensitivity
    runs (:data:`SENSITIVITY`) with 3, at 10,000 episodes."""
    return _plan("full", (0, 1, 2, 3, 4), (0, 1, 2), PAPER_EPISODES, SENSITIVITY)


def quick_plan() -> Plan:
    """The same eight trainings on a small budget: 2 seeds per algorithm, 1 per ablation, 300 episodes."""
    return _plan("quick", (0, 1), (0,), QUICK_EPISODES)


def read_plan(path) -> Plan:
    """A plan from a JSON file (the form ``DIR/plan.json`` records), refused clearly when malformed."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ReproduceError(f"plan file {path} is unreadable ({err})") from None
    try:
        return Plan.from_dict(data)
    except (TypeError, ReproduceError) as err:
        raise ReproduceError(f"plan file {path}: {err}") from None


# ---- one training ----------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=4)
def _training_env(scenario_ids: tuple[str, ...], t_max: int | None):
    """The training environment, as ``mudpit train`` builds it; one per process and world (building
    the 768-scenario bank takes seconds)."""
    from mudpit.env.config import EnvConfig
    from mudpit.env.functional import MudPitEnv

    config = EnvConfig() if t_max is None else EnvConfig(t_max=t_max)
    return MudPitEnv("train", config=config, scenario_ids=scenario_ids or None)


def _algorithm_and_world(t: Training):
    """(algorithm, env params) of the training."""
    env = _training_env(t.scenario_ids, t.t_max)
    return registry.make_algorithm(t.algo, env, t.variant, **dict(t.config)), env.default_params


def training_status(t: Training, run_dir: Path) -> str:
    """``"new"``, ``"unfinished"`` or ``"done"``; a directory holding another run raises
    :class:`ReproduceError` naming it. Only an existing checkpoint needs the training's world built."""
    from mudpit.experiments.training.budget import plan
    from mudpit.experiments.training.train import run_description

    if not checkpoint.exists(run_dir):
        return "new"
    try:
        meta = checkpoint.read_metadata(run_dir)
    except checkpoint.CheckpointError as err:
        raise ReproduceError(f"{err} (it is the plan's training {t.name!r})") from None
    algo, env_params = _algorithm_and_world(t)
    run = plan(algo, env_params, t.seeds, t.episodes, t.chunk_iterations, t.variant)
    expected = {
        "algorithm": algo.name,
        "variant": t.variant,
        "config_hash": checkpoint.config_hash(run_description(algo, run, env_params)),
        "package_version": _package_version(),
    }
    differs = [k for k, v in expected.items() if meta.get(k) != v]
    if differs:
        found = meta.get("run") or {}
        raise ReproduceError(
            f"{run_dir} holds another training than the plan's {t.name!r} (other {', '.join(differs)}; "
            f"it is {meta.get('algorithm')}/{meta.get('variant')} seeds {found.get('seeds')} episodes "
            f"{found.get('episodes')}, the plan wants {t.algo}/{t.variant} seeds {list(t.seeds)} episodes "
            f"{t.episodes}): move or delete {run_dir}, or reproduce into another --out"
        )
    return "done" if int(meta.get("iterations", 0)) >= run.iterations else "unfinished"


def _package_version() -> str:
    import mudpit

    return mudpit.__version__


def run_training(t: Training, run_dir, show_progress: bool = True) -> dict:
    """Train (or resume) one training of a plan into ``run_dir``; a JSON-able summary."""
    from mudpit.experiments.training.train import train

    algo, env_params = _algorithm_and_world(t)
    result = train(
        algo,
        env_params,
        t.seeds,
        t.episodes,
        run_dir,
        chunk_iterations=t.chunk_iterations,
        variant=t.variant,
        show_progress=show_progress,
    )
    return {
        "name": t.name,
        "episodes_per_seed": result.episodes_per_seed,
        "env_steps_per_seed": result.env_steps_per_seed,
        "wall_s": round(result.wall_s, 1),
        "total_wall_s": round(result.total_wall_s, 1),
        "success_rate": result.final_success_rate,
    }


def _train_task(training: dict, run_dir: str) -> dict:
    """A Ray task's body: plain data in and out, so that Ray only ships names and numbers."""
    return run_training(Training.from_dict(training), Path(run_dir), show_progress=False)


# ---- the estimate ----------------------------------------------------------------------------------------


def estimate_training(t: Training, done_iterations: int = 0, iterations: int = 2) -> dict:
    """The predicted wall time of training ``t`` on this machine, from a short measured run of it: its
    own algorithm, variant, config and seeds, compiled and timed for ``iterations`` iterations
    (:func:`mudpit.experiments.training.bench.measure_training`), scaled to its remaining iterations,
    one log-and-checkpoint write per chunk and a compile per chunk length."""
    from mudpit.experiments.training.bench import measure_training
    from mudpit.experiments.training.budget import plan

    algo, env_params = _algorithm_and_world(t)
    run = plan(algo, env_params, t.seeds, t.episodes, t.chunk_iterations, t.variant)
    remaining = dataclasses.replace(run, iterations=max(run.iterations - done_iterations, 0))
    if remaining.iterations == 0:
        return {"name": t.name, "remaining_iterations": 0, "predicted_s": 0.0}
    times, _ = measure_training(algo, env_params, t.seeds, iterations)
    return {
        "name": t.name,
        "seeds": len(t.seeds),
        "remaining_iterations": remaining.iterations,
        "compile_s": round(times.compile_s, 1),
        "iteration_s": round(times.iteration_s, 4),
        "write_s": round(times.write_s, 2),
        "predicted_s": round(times.predicted_wall_s(remaining), 1),
    }


def estimate_plan(plan: Plan, out_dir=None, *, iterations: int = 2, echo=print) -> dict:
    """Predicted wall time of ``plan`` on this machine, training by training (a line each as it is
    measured), from a short measured run of each; under ``out_dir`` a finished training counts 0 and an
    unfinished one its remaining iterations. Written to ``out_dir/estimate.json`` when given."""
    runs_dir = None if out_dir is None else Path(out_dir) / "runs"
    rows = []
    for t in plan.trainings:
        status = "new" if runs_dir is None else training_status(t, runs_dir / t.name)
        if status == "done":
            rows.append({"name": t.name, "remaining_iterations": 0, "predicted_s": 0.0})
        else:
            meta = checkpoint.read_metadata(runs_dir / t.name) if status == "unfinished" else {}
            rows.append(estimate_training(t, int(meta.get("iterations", 0)), iterations))
        echo(_estimate_line(rows[-1]))
    total = sum(r["predicted_s"] for r in rows)
    echo(f"estimate: {_hours(total)} of training for the {plan.name!r} plan on this machine, plus the report")
    studies = study_estimates(plan, rows)
    for study in studies:
        echo(_study_line(study))
    result = {"plan": plan.name, "trainings": rows, "predicted_s": round(total, 1), "studies": studies}
    if out_dir is not None:
        atomic_write_text(Path(out_dir) / "estimate.json", json.dumps(result, indent=1))
    return result


def study_estimates(plan: Plan, rows: list[dict]) -> list[dict]:
    """The predicted wall time of one study (:data:`STUDY_TRIALS` trials of :data:`STUDY_EPISODES`
    episodes on :data:`STUDY_SEEDS` seeds) per algorithm whose as-printed training the plan measured:
    its per-iteration time scaled to the study's seeds (they are vmapped on one core, so the time grows
    with their count), the trial's share of the iterations, and one compile per trial. No trial pruned
    and the validation evaluations left out: about what ``mudpit tune`` takes on one worker."""
    out = []
    for t, r in zip(plan.trainings, rows, strict=True):
        if not t.is_command_line or t.variant != "full" or t.config or r.get("remaining_iterations", 0) == 0:
            continue
        iterations = math.ceil(r["remaining_iterations"] * STUDY_EPISODES / t.episodes)
        trial_s = iterations * r["iteration_s"] * STUDY_SEEDS / r["seeds"] + r["compile_s"]
        out.append({"algorithm": t.algo, "trials": STUDY_TRIALS, "trial_s": round(trial_s, 1),
                    "predicted_s": round(STUDY_TRIALS * trial_s, 1)})  # fmt: skip
    return out


def _study_line(s: dict) -> str:
    return (
        f"a study of {s['algorithm']} (mudpit tune --algo {s['algorithm']} --trials {s['trials']} --episodes "
        f"{STUDY_EPISODES}, {STUDY_SEEDS} seeds): {s['trial_s']:,.0f} s a trial, {_hours(s['predicted_s'])} "
        "on one worker"
    )


def tuned_plan(plan: Plan) -> tuple[Plan, list[str]]:
    """``plan`` with each training of an algorithm that ships a ``tuned`` preset (docs/tuning.md) trained
    with it (its own overrides on top), and the algorithms that ship none."""
    from mudpit.experiments.training.presets import read_preset, shipped_presets

    trainings, missing = [], []
    for t in plan.trainings:
        if "tuned" not in shipped_presets(t.algo):
            missing.append(t.algo)
            trainings.append(t)
            continue
        preset = read_preset("tuned", t.algo)["overrides"]
        trainings.append(dataclasses.replace(t, config=tuple({**preset, **dict(t.config)}.items())))
    return Plan(f"{plan.name}-tuned", tuple(trainings)), sorted(set(missing))


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h ({seconds:,.0f} s)"


def _estimate_line(r: dict) -> str:
    if r["remaining_iterations"] == 0:
        return f"{r['name']}: finished, 0 s"
    return (
        f"{r['name']}: {r['remaining_iterations']:,} iterations of {r['seeds']} seed(s) at "
        f"{r['iteration_s']:.3f} s, compile {r['compile_s']:.0f} s: {_hours(r['predicted_s'])}"
    )


# ---- the status -------------------------------------------------------------------------------------------


def plan_status(plan: Plan, out_dir, window: int = 500) -> list[dict]:
    """Per training of ``plan`` under ``out_dir/runs``: its name and command, ``new``, ``unfinished`` or
    ``done``, iterations done of its budget, wall time over every sitting, the estimate's prediction
    (``out_dir/estimate.json``, when there is one) and each seed's training S.R. over its last
    ``window`` episodes, in %. Reads checkpoints and logs only (a run of another training is refused
    as :func:`training_status` refuses it); nothing is trained."""
    from mudpit.experiments.store.episodes import load_log
    from mudpit.experiments.training.budget import plan as run_plan
    from mudpit.experiments.training.progress import recent_means

    out_dir = Path(out_dir)
    predicted = {}
    if (out_dir / "estimate.json").is_file():
        try:
            estimate = json.loads((out_dir / "estimate.json").read_text())
            predicted = {r["name"]: r["predicted_s"] for r in estimate["trainings"] if r["predicted_s"]}
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ReproduceError(f"{out_dir / 'estimate.json'} is unreadable ({err}); delete it") from None
    rows = []
    for t in plan.trainings:
        run_dir = out_dir / "runs" / t.name
        state = training_status(t, run_dir)
        algo, env_params = _algorithm_and_world(t)
        budget = run_plan(algo, env_params, t.seeds, t.episodes, t.chunk_iterations, t.variant).iterations
        row = {"name": t.name, "command": t.command(Path("runs")), "status": state, "iterations": 0,
               "budget_iterations": budget, "wall_s": None, "predicted_s": predicted.get(t.name),
               "success_pct": []}  # fmt: skip
        if state != "new":
            meta = checkpoint.read_metadata(run_dir)
            cols = load_log(run_dir / "episodes.npz", meta).columns()
            row |= {
                "iterations": int(meta.get("iterations", 0)),
                "wall_s": meta.get("total_wall_s"),
                "episodes_per_seed": meta.get("episodes_per_seed"),
                "env_steps_per_seed": meta.get("env_steps_per_seed"),
                "success_pct": [round(100 * m, 1) for m in recent_means(cols, t.seeds, window, "success")],
            }
        rows.append(row)
    return rows


def status_line(row: dict) -> str:
    wall = "-" if row["wall_s"] is None else f"{row['wall_s']:,.0f} s"
    predicted = "-" if row["predicted_s"] is None else f"{row['predicted_s']:,.0f} s"
    success = ", ".join(f"{v:.1f}" for v in row["success_pct"]) or "-"
    return (
        f"{row['name']}: {row['status']}, {row['iterations']}/{row['budget_iterations']} iterations, wall "
        f"{wall} (estimate {predicted}), training S.R. per seed over the last 500 episodes {success} %"
    )


# ---- the whole plan --------------------------------------------------------------------------------------


def check_plan_file(plan: Plan, out_dir: Path) -> bool:
    """True when ``out_dir/plan.json`` records ``plan``, False when there is none; a directory started
    with another plan is refused."""
    path = out_dir / PLAN_FILE
    if not path.exists():
        return False
    recorded = read_plan(path)
    if recorded != plan:
        raise ReproduceError(
            f"{out_dir} was started with the {recorded.name!r} plan ({path}), this command runs the "
            f"{plan.name!r} plan: rerun it as it was started, or reproduce into another --out"
        )
    return True


def reproduce(
    plan: Plan,
    out_dir,
    *,
    estimate: bool = False,
    report: bool = True,
    ray: bool = False,
    ray_address: str | None = None,
    ray_num_cpus: float = 1.0,
    show_progress: bool = True,
    echo=print,
) -> dict:
    """Run every training of ``plan`` not yet done under ``out_dir/runs``, then write the report.

    Everything is checked before anything runs: the plan file, every existing run directory, and (when
    ``report``) that the report module is installed. With ``estimate`` the predicted wall time of each
    training still to run is measured and printed first (:func:`estimate_plan`). Returns
    ``{"trainings": {name: status or summary}, "report": path or None}``."""
    out_dir = Path(out_dir)
    runs_dir = out_dir / "runs"
    if report and importlib.util.find_spec("mudpit.experiments.report") is None:
        raise ReproduceError("this mudpit has no report module (mudpit.experiments.report); use --no-report")
    if ray:
        _import_ray()
    recorded = check_plan_file(plan, out_dir)
    todo, summary = [], {}
    for t in plan.trainings:
        run_dir = runs_dir / t.name
        status = training_status(t, run_dir)
        if status == "done":
            echo(f"{t.name}: finished in {run_dir}, skipped")
            summary[t.name] = "skipped"
        else:
            todo.append(t)
    if not recorded:
        atomic_write_text(out_dir / PLAN_FILE, json.dumps(plan.to_dict(), indent=1))
    if estimate and todo:
        estimate_plan(plan, out_dir, echo=echo)
    if ray:
        summary |= _run_on_ray(todo, runs_dir, ray_address, ray_num_cpus, echo)
    else:
        for t in todo:
            echo(_start_line(t, runs_dir))
            summary[t.name] = run_training(t, runs_dir / t.name, show_progress)
            echo(_done_line(summary[t.name]))
    report_path = None
    if report:
        from mudpit.experiments.report import write_report

        report_path = write_report(runs_dir=runs_dir, out_dir=out_dir / "report", progress=show_progress)
        echo(f"report: {report_path}")
    return {"trainings": summary, "report": None if report_path is None else str(report_path)}


def _start_line(t: Training, runs_dir: Path) -> str:
    verb = "resuming" if checkpoint.exists(runs_dir / t.name) else "starting"
    command = t.command(runs_dir) if t.is_command_line else "a custom plan's training"
    return f"{t.name}: {verb} ({command})"


def _done_line(s: dict) -> str:
    episodes = ", ".join(f"{n:,}" for n in s["episodes_per_seed"])
    return (
        f"{s['name']}: done, {episodes} episodes per seed, {s['env_steps_per_seed']:,} env steps per seed, "
        f"{s['wall_s']:.0f} s ({s['total_wall_s']:.0f} s over every sitting), "
        f"success over the last 500 episodes {100 * s['success_rate']:.1f} %"
    )


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ReproduceError("--ray needs Ray: pip install 'mudpit[ray]'") from None
    return ray


def _run_on_ray(todo, runs_dir: Path, address: str | None, num_cpus: float, echo) -> dict:
    """Each training as one Ray task; the driver waits for them as they finish. A Ray already started
    by the caller is used as it is; one started here is shut down here."""
    ray = _import_ray()
    if num_cpus <= 0:
        raise ReproduceError(f"--ray-cpus must be > 0, got {num_cpus}")
    started_here = not ray.is_initialized()
    if started_here:
        # the workers compile through the same persistent cache as this process, when one is set
        env = {k: os.environ[k] for k in ("JAX_COMPILATION_CACHE_DIR", "XLA_FLAGS") if k in os.environ}
        ray.init(address=address, runtime_env={"env_vars": env} if env else None)
    try:
        task = ray.remote(num_cpus=num_cpus)(_train_task)
        pending = {}
        for t in todo:
            echo(_start_line(t, runs_dir))
            pending[task.remote(t.to_dict(), str(runs_dir / t.name))] = t.name
        done = {}
        while pending:
            (ready,), _ = ray.wait(list(pending), num_returns=1)
            name = pending.pop(ready)
            done[name] = ray.get(ready)
            echo(_done_line(done[name]))
        return done
    finally:
        if started_here:
            ray.shutdown()
