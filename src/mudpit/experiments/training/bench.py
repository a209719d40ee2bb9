"""``mudpit bench --train --algo A``: how fast training runs, and where the time goes.

On the training set (768 scenarios) with the algorithm's default config and one seed, this times

* one **training iteration** (rollout of ``steps_per_iteration`` environment steps + its updates), as
  :func:`mudpit.experiments.training.train.train` runs it (compiled once, then ``iterations`` timed calls);
* the **simulation** alone: the same number of steps of the same vmapped environments with uniform
  random actions (the MDP step with auto-reset, no networks);
* the **logging**: extracting the finished episodes of one iteration's log on the host, writing the
  NPZ log and a checkpoint.

Network time is iteration minus simulation (actor forward passes during the rollout, critic
evaluations, gradient steps). Wall time per 1,000 episodes is that of the budget's 1,000 x T_max
steps (:func:`mudpit.experiments.training.budget.step_budget`).
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import jax

from mudpit.agents.registry import make_algorithm
from mudpit.agents.training import env_loop_init, env_loop_step
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store.episodes import EpisodeLog
from mudpit.experiments.training.budget import CHUNK_STEPS, RunPlan, step_budget
from mudpit.experiments.training.train import _programs


def _timed(fn, *args, repeats: int):
    out = fn(*args)
    jax.block_until_ready(out)  # compile + first call
    t0 = time.perf_counter()
    for _ in range(repeats):
        out = fn(*args)
        jax.block_until_ready(out)
    return out, (time.perf_counter() - t0) / repeats


@dataclass(frozen=True)
class TrainingTimes:
    """What one training costs on this machine, measured (s): the compile (with the first iteration),
    one iteration of every seed, and writing one chunk's log and checkpoint."""

    compile_s: float
    iteration_s: float
    write_s: float

    def predicted_wall_s(self, run: RunPlan) -> float:
        """Wall time of the whole run: its iterations, a write per chunk, and a compile per distinct
        chunk length (a last, shorter chunk is another program)."""
        lengths = 1 if run.iterations % run.chunk_iterations == 0 else 2
        return lengths * self.compile_s + run.iterations * self.iteration_s + run.chunks * self.write_s


def measure_training(algo, env_params, seeds, iterations: int = 3):
    """(times, train state) of ``algo`` on ``seeds`` (vmapped and split over the
    devices as :func:`~mudpit.experiments.training.train.train` runs them): one-iteration chunks,
    compiled once, then ``iterations`` timed; the log and checkpoint written once to a scratch folder."""
    if iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {iterations}")
    programs = _programs(algo, len(seeds))
    ts = programs.init(tuple(seeds), env_params)
    t0 = time.perf_counter()
    ts, logs = programs.chunk(ts, env_params, 1)
    jax.block_until_ready(ts)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iterations):
        ts, logs = programs.chunk(ts, env_params, 1)
        jax.block_until_ready(ts)
    iteration_s = (time.perf_counter() - t0) / iterations
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        log = EpisodeLog()
        log.add(logs, tuple(seeds), 0, algo.steps_per_iteration)
        log.save(Path(tmp) / "episodes.npz")
        identity = checkpoint.Identity(algo.name, "full", "bench", "bench")
        checkpoint.save(Path(tmp), ts, identity, {"iterations": 1, "log_rows": len(log)})
        write_s = time.perf_counter() - t0
    return TrainingTimes(compile_s, iteration_s, write_s), ts


def benchmark_training(algo_name: str, iterations: int = 3) -> dict:
    if iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {iterations}")
    env = MudPitEnv("train")
    t0 = time.perf_counter()
    env_params = env.default_params
    jax.block_until_ready(env_params)
    build_s = time.perf_counter() - t0
    algo = make_algorithm(algo_name, env)
    times, ts = measure_training(algo, env_params, (0,), iterations)
    iteration_s = times.iteration_s

    num_envs = ts.loop.obs.shape[1]
    steps = algo.steps_per_iteration // num_envs

    @jax.jit
    def simulate(loop, key, env_params):
        def body(loop, k):
            k_a, k_e = jax.random.split(k)
            action = jax.random.uniform(k_a, (num_envs, 2), minval=-1.0, maxval=1.0)
            return env_loop_step(env, loop, action, k_e, env_params)[0], None

        return jax.lax.scan(body, loop, jax.random.split(key, steps))[0]

    loop = env_loop_init(env, jax.random.PRNGKey(1), env_params, num_envs)
    _, simulation_s = _timed(simulate, loop, jax.random.PRNGKey(2), env_params, repeats=iterations)

    steps_per_s = algo.steps_per_iteration / iteration_s
    steps_1000 = step_budget(1000, env_params.config.t_max)
    # A run writes its log and checkpoint once per chunk (~CHUNK_STEPS steps per seed), not per iteration.
    per_1000 = steps_1000 / steps_per_s + times.write_s * steps_1000 / CHUNK_STEPS
    return {
        "algorithm": algo_name,
        "backend": jax.default_backend(),
        "devices": jax.local_device_count(),
        "num_envs": num_envs,
        "steps_per_iteration": algo.steps_per_iteration,
        "bank_build_s": round(build_s, 1),
        "compile_s": round(times.compile_s, 1),
        "iteration_s": round(iteration_s, 3),
        "env_steps_per_s": round(steps_per_s),
        "simulation_s": round(simulation_s, 3),
        "network_s": round(max(iteration_s - simulation_s, 0.0), 3),
        "logging_s": round(times.write_s, 3),
        "wall_s_per_1000_episodes": round(per_1000, 1),
        "wall_min_for_10000_episodes": round(10 * per_1000 / 60.0, 1),
    }


def format_report(r: dict) -> str:
    it = r["iteration_s"]
    share = lambda x: f"{100 * x / it:5.1f} %" if it else "-"  # noqa: E731
    lines = [
        f"Training throughput: {r['algorithm']} ({r['backend']}, {r['devices']} device(s), "
        f"{r['num_envs']} envs, {r['steps_per_iteration']} steps per iteration)",
        f"  scenario bank build        {r['bank_build_s']:8.1f} s",
        f"  compile (first iteration)  {r['compile_s']:8.1f} s",
        f"  one iteration              {it:8.3f} s   {r['env_steps_per_s']:,} env steps/s",
        f"    simulation               {r['simulation_s']:8.3f} s   {share(r['simulation_s'])}",
        f"    network updates          {r['network_s']:8.3f} s   {share(r['network_s'])}",
        f"  logging + checkpoint       {r['logging_s']:8.3f} s   per chunk (~{CHUNK_STEPS:,} steps) written",
        f"  wall time per 1,000 episodes (256,000 steps)  {r['wall_s_per_1000_episodes']:.1f} s",
        f"  the 10,000-episode budget                      {r['wall_min_for_10000_episodes']:.1f} min",
    ]
    return "\n".join(lines)
