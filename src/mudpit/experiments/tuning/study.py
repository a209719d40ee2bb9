"""``mudpit tune``: an Optuna study of one algorithm's unprinted choices, on the validation pits.

``mudpit tune --algo A [--variant V] --trials N --episodes E --seeds S --out DIR [--jobs J]``

* **A trial** samples a setting from the algorithm's space (:mod:`.spaces`, TPE), trains it on the
  fitting pits (the training set less the validation pits, :mod:`.validation`) for E episodes' steps
  per seed, exactly as ``mudpit train`` does (the same resumable run, in ``DIR/trials/NNNN``), and
  scores it on the validation pits: each seed's mean-action policy, one episode per pit, its S.R. in %
  minus 0.01 x its A.E.T. in s (the tie-break: A.E.T. is at most 25.6 s, so it never outweighs one pit
  of 96), the mean over seeds. The first trial of every study is the as-printed setting.
* **Pruning.** Halfway through its budget a trial is scored the same way and reported; Optuna's median
  rule stops it when it is below the median of the trials before it at that point (from the sixth
  trial on). ``--no-prune`` trains every trial to the end.
* **Storage.** The study lives in an Optuna RDB storage: ``DIR/study.db`` (SQLite) unless ``--storage
  URL`` names another (PostgreSQL, for workers on several machines). Every trial keeps its settings,
  seeds, wall time, validation figures, the source commit and its state; a failing trial is recorded
  as failed with its one-line error, and the study goes on.
* **Resuming.** The same command continues the study until N trials have ended (completed, pruned or
  failed by an error). A trial whose worker died (``kill -9``, a lost machine) is found by its
  heartbeat, or at once when its worker ran on this machine and its PID is gone, and is run again
  with the same settings in the same run directory, so its training resumes from its last checkpoint;
  a trial stopped by Ctrl-C or SIGTERM likewise. No finished trial is lost or run twice.
* **Workers.** ``--jobs J`` runs J workers, each a process on one CPU core
  (``--xla_force_host_platform_device_count=1``), joined to the one study; more workers, on this machine
  or others, join by running the same command against the same ``--storage``. A study's identity (the
  algorithm, variant, budget, seeds, fixed ``--set`` items and space) is stored with it, and a command
  that differs is refused, naming the fields.
* ``optuna-dashboard sqlite:///DIR/study.db`` shows the study while it runs; ``--summary`` writes its
  table, importances and plot (:mod:`.summary`).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from mudpit.experiments.store.checkpoint import source_commit
from mudpit.experiments.store.files import writable_directory
from mudpit.experiments.tuning.spaces import as_printed_params, config_overrides, space_to_json
from mudpit.experiments.tuning.validation import VALIDATION_PERIOD

#: The study's SQLite file in ``--out`` when no ``--storage`` is given.
STUDY_FILE = "study.db"
#: Seconds between a running trial's heartbeats, and without one before it counts as dead.
HEARTBEAT_S = 30
GRACE_S = 120
#: Trials sampled at random before TPE models the study, and before the median rule may prune.
STARTUP_TRIALS = 6
#: Seeds of the samplers: the study's name hashed, + trials so far x this + the worker's index
#: (:func:`sampler_for`).
WORKER_SEED_STRIDE = 1000
#: The A.E.T. weight of the objective (module docstring).
AET_WEIGHT = 0.01
#: The user attribute a trial stopped by Ctrl-C / SIGTERM carries, so a resumed study runs it again.
INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class StudySpec:
    """What a study is: stored with it, and compared when a command joins it."""

    algorithm: str
    variant: str
    episodes: int
    seeds: tuple[int, ...]
    fixed: dict  # the --set items of every trial, parsed: {"algo": {...}, "env": {...}}
    space: tuple  # of spaces.Param
    prune: bool = True

    @property
    def name(self) -> str:
        return f"{self.algorithm}-{self.variant}"

    def identity(self) -> dict:
        return {
            "algorithm": self.algorithm,
            "variant": self.variant,
            "episodes": self.episodes,
            "seeds": list(self.seeds),
            "fixed": self.fixed,
            "space": space_to_json(self.space),
            "prune": self.prune,
            "validation": f"training-set pits with (i_mu + i_b + i_d) mod {VALIDATION_PERIOD} == 0",
        }


def default_storage(out) -> str:
    return f"sqlite:///{Path(out).resolve() / STUDY_FILE}"


def _storage(url: str, heartbeat_s: int, grace_s: int):
    import optuna

    # SQLite under several processes: wait for a lock instead of failing at once.
    engine = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeats: since 2.8
            return optuna.storages.RDBStorage(
                url,
                engine_kwargs=engine,
                heartbeat_interval=heartbeat_s,
                grace_period=grace_s,
                heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(),
            )
    except Exception as err:  # SQLAlchemy's errors for a bad URL, a missing driver, an unreachable server
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"cannot open the study storage {url}: {first}; check --storage or --out") from None


def sampler_for(study_name: str, trials_so_far: int, worker: int):
    """Optuna's TPE for the next trial, seeded by the study's name, how many trials the study holds and
    the worker's index (``MUDPIT_TUNE_WORKER``, which ``run_workers`` sets). One fixed seed made a
    resumed worker draw its first random settings again, two workers the same ones, and every study the
    same first draws of the fields they share: measured, SAC's trials 6 and 7 repeated trials 2 and 3
    after a restart, and PPO's trial 1 took TAMPO's trial 1's rollout, clipping and sigma_init. With one
    worker the draws still follow from the command and the study's history alone."""
    import zlib

    import optuna

    seed = (zlib.crc32(study_name.encode()) + trials_so_far * WORKER_SEED_STRIDE + worker) % 2**32
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=STARTUP_TRIALS, constant_liar=True)


def worker_index() -> int:
    """This worker's index among ``mudpit tune --jobs`` workers (0 for a worker started alone)."""
    text = os.environ.get("MUDPIT_TUNE_WORKER", "0")
    if not text.isdigit() or int(text) >= WORKER_SEED_STRIDE:
        raise ValueError(f"MUDPIT_TUNE_WORKER must be an integer in [0, {WORKER_SEED_STRIDE}), got {text!r}")
    return int(text)


def open_study(spec: StudySpec, storage_url: str, heartbeat_s: int = HEARTBEAT_S, grace_s: int = GRACE_S):
    """The study of ``spec`` in ``storage_url``, created (with the as-printed trial queued first) or
    joined; refused when the stored study is another one. Returns (study, storage)."""
    import optuna

    # A failed trial is one line of ours (Worker.objective), not Optuna's warning with its traceback.
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    storage = _storage(storage_url, heartbeat_s, grace_s)
    pruner = (
        optuna.pruners.MedianPruner(n_startup_trials=STARTUP_TRIALS - 1)
        if spec.prune
        else optuna.pruners.NopPruner()
    )
    study = optuna.create_study(
        study_name=spec.name,
        storage=storage,
        sampler=sampler_for(spec.name, 0, 0),
        pruner=pruner,
        direction="maximize",
        load_if_exists=True,
    )
    identity = json.loads(json.dumps(spec.identity()))  # as the storage gives it back
    stored = study.user_attrs.get("identity")
    if stored is None:
        study.set_user_attr("identity", identity)
        study.set_user_attr("commit", source_commit())
        params = as_printed_params(spec.algorithm, spec.variant, spec.space, spec.fixed["algo"])
        study.enqueue_trial(params, user_attrs={"as_printed": True})
    elif stored != identity:
        differ = sorted(k for k in set(stored) | set(identity) if stored.get(k) != identity.get(k))
        raise ValueError(
            f"the study {spec.name!r} in {storage_url} was made with other {', '.join(differ)}; give the "
            "same command as it was started with, or another --out (or --storage)"
        )
    return study, storage


def ended(trial) -> bool:
    """A trial that counts towards ``--trials``: completed, pruned, or failed by its own error (a
    trial whose worker died or was interrupted is run again instead)."""
    from optuna.trial import TrialState

    if trial.state in (TrialState.COMPLETE, TrialState.PRUNED):
        return True
    return trial.state == TrialState.FAIL and "error" in trial.user_attrs


def _alive_here(trial) -> bool | None:
    """Whether a running trial's worker is alive, when it ran on this machine (else None)."""
    attrs = trial.user_attrs
    if attrs.get("host") != socket.gethostname() or not isinstance(attrs.get("pid"), int):
        return None
    try:
        os.kill(attrs["pid"], 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(study, storage) -> list[int]:
    """Queue again the trials that will not end by themselves: running trials whose worker on this
    machine is gone, and trials stopped by an interrupt that no later trial repeats. Returns their
    numbers. (Dead workers elsewhere are Optuna's heartbeat's to find.)"""
    import optuna
    from optuna.storages import RetryHeartbeatStaleTrialCallback
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    retried = {n for t in trials for n in t.system_attrs.get("retry_history", [])}
    again = []
    for t in trials:
        if t.state == TrialState.RUNNING and _alive_here(t) is False:
            storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
            again.append(t)
        elif t.state == TrialState.FAIL and t.user_attrs.get(INTERRUPTED) and t.number not in retried:
            again.append(t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        for t in again:
            RetryHeartbeatStaleTrialCallback()(study, storage.get_trial(t._trial_id))
    return [t.number for t in again]


def run_dir_of(out, trial) -> Path:
    """``DIR/trials/NNNN``: a trial run again keeps the first attempt's directory, so it resumes."""
    (frozen,) = [t for t in trial.study.get_trials(deepcopy=False) if t.number == trial.number]
    first = frozen.system_attrs.get("failed_trial")  # the retry callback's record of the original
    return Path(out) / "trials" / f"{trial.number if first is None else first:04d}"


def validation_score(result: dict) -> tuple[float, list[dict]]:
    """The objective from an evaluation result on the validation pits (module docstring), with each
    seed's S.R. and A.E.T. A seed without an escape counts its A.E.T. as the episode's length."""
    t_max_s = result["env_config"]["t_max"] * result["env_config"]["dt"]
    per_seed = [
        {"seed": p["seed"], "sr_pct": p["sr_pct"], "aet_s": p["aet_s"] if p["aet_s"] is not None else t_max_s}
        for p in result["per_seed"]
    ]
    scores = [p["sr_pct"] - AET_WEIGHT * p["aet_s"] for p in per_seed]
    return sum(scores) / len(scores), per_seed


@dataclass
class Worker:
    """One process's share of a study: the banks built once, then trial after trial."""

    spec: StudySpec
    out: Path
    storage_url: str
    trials: int
    heartbeat_s: int = HEARTBEAT_S
    grace_s: int = GRACE_S
    echo: object = print
    pits: tuple | None = None  # (fitting, validation) scenarios; None: split_training_set()'s
    chunk_iterations: int | None = None  # None: mudpit train's checkpoint spacing

    def __post_init__(self):
        from mudpit.env.config import EnvConfig
        from mudpit.env.functional import make_params
        from mudpit.experiments.evaluation.evaluate import env_params_for
        from mudpit.experiments.tuning.validation import split_training_set

        self.out = writable_directory(self.out, "study directory (--out)")
        config = EnvConfig(**self.spec.fixed["env"])
        fitting, validation = self.pits or split_training_set()
        self.echo(
            f"building the scenario banks ({len(fitting)} fitting pits, {len(validation)} validation pits)"
        )
        self.config = config
        self.fit_params = make_params(fitting, config)
        self.validation_params = env_params_for(validation, config)
        self.commit = source_commit()

    def _algorithm(self, params: dict):
        from mudpit.agents.registry import make_algorithm
        from mudpit.env.functional import MudPitEnv

        overrides = {
            **self.spec.fixed["algo"],
            **config_overrides(self.spec.algorithm, self.spec.variant, params),
        }
        return make_algorithm(
            self.spec.algorithm, MudPitEnv(config=self.config), self.spec.variant, **overrides
        )

    def _score(self, trial, run_dir: Path) -> tuple[float, list[dict]]:
        from mudpit.experiments.evaluation.trained import RunDirectory, evaluate_trained

        result = evaluate_trained(self.validation_params, RunDirectory.read(run_dir), reps=0)
        trial.set_user_attr("validated_on", [s["id"] for s in result["scenarios"]])
        return validation_score(result)

    def objective(self, trial) -> float:
        import optuna

        t0 = time.perf_counter()
        try:
            score = self._trial(trial)
        except KeyboardInterrupt:
            trial.set_user_attr(INTERRUPTED, True)
            raise
        except optuna.TrialPruned:
            raise
        except Exception as err:
            trial.set_user_attr("error", f"{type(err).__name__}: {err}".splitlines()[0][:500])
            self.echo(f"trial {trial.number}: failed: {trial.user_attrs['error']}")
            raise
        finally:
            trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 1))
        self.echo(f"trial {trial.number}: score {score:.2f} ({time.perf_counter() - t0:.0f} s)")
        return score

    def _trial(self, trial) -> float:
        """Train and score one trial (module docstring), recording what it was in its attributes."""
        import optuna

        from mudpit.experiments.training.budget import plan
        from mudpit.experiments.training.train import train

        for key, value in (("host", socket.gethostname()), ("pid", os.getpid()), ("commit", self.commit)):
            trial.set_user_attr(key, value)
        trial.set_user_attr("seeds", list(self.spec.seeds))
        trial.set_user_attr(INTERRUPTED, False)
        run_dir = run_dir_of(self.out, trial)
        trial.set_user_attr("run_dir", str(run_dir.relative_to(self.out)))
        params = {p.name: p.suggest(trial) for p in self.spec.space}
        trial.set_user_attr("overrides", config_overrides(self.spec.algorithm, self.spec.variant, params))
        algo = self._algorithm(params)
        run = plan(
            algo,
            self.fit_params,
            self.spec.seeds,
            self.spec.episodes,
            self.chunk_iterations,
            self.spec.variant,
        )
        self.echo(f"trial {trial.number}: {params} -> {run_dir}")
        common = dict(
            variant=self.spec.variant,
            chunk_iterations=self.chunk_iterations,
            show_progress=False,
            tensorboard=False,
        )
        if self.spec.prune and run.chunks > 1:
            half = run.chunks // 2
            train(
                algo,
                self.fit_params,
                self.spec.seeds,
                self.spec.episodes,
                run_dir,
                stop_after_chunks=half,
                **common,
            )
            score, _ = self._score(trial, run_dir)
            trial.report(score, half * run.chunk_iterations)
            if trial.should_prune():
                self.echo(f"trial {trial.number}: pruned at half its budget, score {score:.2f}")
                raise optuna.TrialPruned()
        result = train(algo, self.fit_params, self.spec.seeds, self.spec.episodes, run_dir, **common)
        score, per_seed = self._score(trial, run_dir)
        trial.set_user_attr("validation", per_seed)
        trial.set_user_attr("training_success", round(result.final_success_rate, 4))
        return score

    def run(self) -> int:
        """Trials until the study holds ``trials`` ended ones; returns how many this worker ran."""
        study, storage = open_study(self.spec, self.storage_url, self.heartbeat_s, self.grace_s)
        again = recover(study, storage)
        if again:
            self.echo(f"trials {again} lost their worker; they run again and resume their training")
        ran, worker = 0, worker_index()
        while self._under_way(study) < self.trials:
            study.sampler = sampler_for(study.study_name, len(study.get_trials(deepcopy=False)), worker)
            study.optimize(self.objective, n_trials=1, catch=(Exception,), gc_after_trial=True)
            ran += 1
        return ran

    @staticmethod
    def _under_way(study) -> int:
        """Trials ended or running. Another worker's running trial counts, so that workers stop together
        at ``trials``; one whose heartbeat has stopped is failed and queued again first (it would
        otherwise count for ever)."""
        import optuna
        from optuna.trial import TrialState

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
        return sum(ended(t) or t.state == TrialState.RUNNING for t in study.get_trials(deepcopy=False))


def run_workers(argv: list[str], jobs: int, echo=print) -> int:
    """``jobs`` worker processes of the same ``mudpit tune`` command (``argv``, with ``--jobs 1``), each
    shown one CPU core; returns the worst exit status. Ctrl-C and SIGTERM reach every worker."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=1")
    command = [sys.executable, "-m", "mudpit.cli", *argv, "--jobs", "1"]
    procs = [subprocess.Popen(command, env={**env, "MUDPIT_TUNE_WORKER": str(i)}) for i in range(jobs)]
    try:
        return max(p.wait() for p in procs)
    except KeyboardInterrupt:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait()
        raise
