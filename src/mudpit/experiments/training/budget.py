"""A training's budget and plan: which seeds, how many environment steps each, in which chunks.

The nouns that the trainer (:mod:`.train`), its progress bar (:mod:`.progress`) and the benchmarks share,
with the checks of the user's ``--seeds`` and ``--episodes``; :mod:`.train`'s docstring says how the
budget is read."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mudpit.env.functional import EnvParams

#: Environment steps per seed between checkpoints (and host log extractions) when the caller does not
#: set ``chunk_iterations``: ~39 checkpoints over the paper's 2.56 M-step budget, whatever an
#: algorithm's iteration size (off-policy states carry a replay buffer of ~90 MB).
CHUNK_STEPS = 65536
#: Seeds are refused from here up: the episode log stores them as int32 (``EpisodeLog``), and
#: ``jax.random.PRNGKey`` takes a uint32, so every store holds [0, 2^31) exactly. Refused, not stored
#: wide: a wider log column would change the format of every run's log for seeds nobody needs.
SEED_END = 2**31


def parse_seeds(text: str) -> tuple[int, ...]:
    """'0-4' -> (0, 1, 2, 3, 4); '0,3,7' -> (0, 3, 7); '2' -> (2,)."""
    bounds: list[tuple[int, int]] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            bounds.append((int(lo), int(hi) if hi else int(lo)))
    except ValueError:
        raise ValueError(f"--seeds must look like 0-4 or 0,3,7, got {text!r}") from None
    if max(hi for _, hi in bounds) >= SEED_END:  # before range(): 0-99999999999 would fill the memory
        check_seeds((SEED_END,), shown=text)
    return check_seeds(tuple(s for lo, hi in bounds for s in range(lo, hi + 1)), shown=text)


def check_seeds(seeds: tuple[int, ...], shown=None) -> tuple[int, ...]:
    """``seeds``, refused unless they are distinct and in [0, :data:`SEED_END`) (``shown``: as the user
    wrote them)."""
    shown = seeds if shown is None else shown
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"--seeds must name distinct non-negative seeds, got {shown!r}")
    if max(seeds) >= SEED_END:
        raise ValueError(
            f"--seeds must lie in [0, 2^31 - 1 = {SEED_END - 1}] (the episode log stores int32), "
            f"got {shown!r}"
        )
    return seeds


def check_episodes(episodes: int) -> int:
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    return episodes


def step_budget(episodes: int, t_max: int) -> int:
    """Environment steps per seed that ``episodes`` buys: episodes x T_max (module docstring)."""
    return check_episodes(episodes) * t_max


@dataclass(frozen=True)
class RunPlan:
    algorithm: str
    variant: str
    seeds: tuple[int, ...]
    episodes: int
    env_steps_per_seed: int  # the budget, rounded up to whole iterations
    iterations: int
    chunk_iterations: int

    @property
    def chunks(self) -> int:
        return math.ceil(self.iterations / self.chunk_iterations)


def check_shaping_discount(algo_config, env_config) -> None:
    """Refuse a shaped task reward whose discount is not the learner's: potential-based shaping leaves
    the optimal policy unchanged only at the discount the learner optimises (Ng, Harada and Russell
    1999), so ``EnvConfig.shaping_gamma`` must equal the algorithm's ``gamma``."""
    gamma = getattr(algo_config, "gamma", None)
    if env_config.reward == "ticr" or gamma is None or gamma == env_config.shaping_gamma:
        return
    raise ValueError(
        f"reward={env_config.reward} shapes with shaping_gamma = {env_config.shaping_gamma} but the learner "
        f"discounts with gamma = {gamma}; the shaping keeps the optimal policy only at the learner's "
        f"discount: --set shaping_gamma={gamma}"
    )


def plan(algo, env_params: EnvParams, seeds, episodes: int, chunk_iterations: int | None, variant: str):
    check_shaping_discount(algo.config, env_params.config)
    if chunk_iterations is None:
        chunk_iterations = max(1, round(CHUNK_STEPS / algo.steps_per_iteration))
    if chunk_iterations < 1:
        raise ValueError(f"chunk_iterations must be >= 1, got {chunk_iterations}")
    per_iter = algo.steps_per_iteration
    iterations = math.ceil(step_budget(episodes, env_params.config.t_max) / per_iter)
    return RunPlan(
        algorithm=algo.name,
        variant=variant,
        seeds=tuple(seeds),
        episodes=episodes,
        env_steps_per_seed=iterations * per_iter,
        iterations=iterations,
        chunk_iterations=min(chunk_iterations, iterations),
    )
