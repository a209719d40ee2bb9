"""A privileged receding-horizon planner: the cross-entropy method through the environment step itself.

What it knows: everything. At every control step it copies the environment state (scenario, pose,
ruts, wheel spins, filtered commands) and rolls candidate action sequences forward through
:func:`mudpit.env.functional.step_to`, the same mapping, filter and simulator every agent is scored by.
So whatever it reaches is reachable in this world by *some* controller that drives through the action
interface: with the scripted manoeuvres it makes up the ceiling of a scenario.

Objective (written here because it is not the MDP's reward, which other work re-weights): over one
horizon, lexicographically

1. escape (the drum leaves the rim ellipse; ``escape_bonus``), and escape sooner (``time_bonus`` times
   the fraction of the horizon left when it happens);
2. climb higher: the peak climb height d - h_sink over the horizon, divided by the depth;
3. never overturn or go non-finite (``-failure_penalty``).

The peak, not the final, climb height is scored, so a plan may back down a wall to gain a run-up if
the climb it then makes is higher.

Search: ``samples`` sequences of ``horizon`` steps around the current mean plan; the perturbation is
drawn per knot of ``hold`` steps and held (a piecewise-constant throttle and steering, as an operator
moves the levers; independent per-step noise is filtered away by Eq. 11 and by the machine).
``iterations`` rounds of CEM refit the mean to the ``elites`` best; the incumbent plan is always one of
the candidates, so a round never loses the best plan it had. The first action is applied and the plan,
shifted by one step, warm-starts the next step's search: the plan is revised every control step.
Revising every step costs no more than every few steps would under ``jax.vmap``, where a conditional
replan evaluates both branches anyway; the cost is ``samples * horizon * iterations`` environment
steps per control step.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mudpit.env.functional import select_state, step_to


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PlannerState:
    plan: jax.Array  # (horizon, 2): the mean action sequence, first row next
    key: jax.Array  # the planner's own PRNG key


@dataclass(frozen=True)
class CEMPlanner:
    """Receding-horizon CEM over vmapped rollouts of the environment step (see the module docstring)."""

    samples: int = 32
    horizon: int = 30  # control steps: 3 s, about one wall climb at the speeds a stall happens
    hold: int = 5  # steps per knot of the perturbation
    iterations: int = 2
    elites: int = 6
    noise_std: float = 0.6  # of the normalised action, per knot
    escape_bonus: float = 10.0
    time_bonus: float = 5.0
    failure_penalty: float = 10.0

    def __post_init__(self):
        if self.horizon % self.hold or self.horizon < self.hold:
            raise ValueError(f"horizon ({self.horizon}) must be a positive multiple of hold ({self.hold})")
        if not 1 <= self.elites < self.samples:
            raise ValueError(f"elites must lie in [1, samples), got {self.elites} of {self.samples}")
        if self.iterations < 1 or self.noise_std <= 0:
            raise ValueError("iterations must be >= 1 and noise_std > 0")

    def init(self, key: jax.Array) -> PlannerState:
        # Start from full throttle straight ahead: the first thing anyone tries.
        plan = jnp.tile(jnp.array([0.0, 1.0], jnp.float32), (self.horizon, 1))
        return PlannerState(plan=plan, key=key)

    def objective(self, env_params, env_state, actions) -> jax.Array:
        """Score of one action sequence from ``env_state`` (higher is better)."""
        depth = env_params.bank.depth[env_state.scenario]

        def body(carry, step):
            state, done, escaped_at, peak, failed = carry
            t, a = step
            _, nxt, _, info = step_to(env_params, state, a)
            peak = jnp.where(done, peak, jnp.maximum(peak, info["climb_height"]))
            escaped_at = jnp.where(~done & info["success"], t + 1, escaped_at)
            failed = failed | (~done & info["failure"])
            # A finished rollout is frozen, as an episode is.
            state = select_state(done, state, nxt)
            done = done | info["terminated"]
            return (state, done, escaped_at, peak, failed), None

        init = (env_state, jnp.bool_(False), jnp.int32(self.horizon + 1), -jnp.inf, jnp.bool_(False))
        steps = (jnp.arange(self.horizon, dtype=jnp.int32), actions)
        (_, _, escaped_at, peak, failed), _ = jax.lax.scan(body, init, steps)
        escaped = escaped_at <= self.horizon
        left = 1.0 - escaped_at / self.horizon
        return (
            jnp.where(escaped, self.escape_bonus + self.time_bonus * left, 0.0)
            + jnp.where(escaped, 1.0, peak / depth)
            - jnp.where(failed, self.failure_penalty, 0.0)
        )

    def search(self, env_params, env_state, plan, key) -> jax.Array:
        """CEM rounds around ``plan``; returns the best sequence found (the incumbent if none beat it)."""
        knots = self.horizon // self.hold
        score = jax.vmap(lambda seq: self.objective(env_params, env_state, seq))

        def round_(carry, k):
            mean, std, best, best_score = carry
            noise = jax.random.normal(k, (self.samples - 1, knots, 2)) * std
            cands = jnp.clip(mean[None] + jnp.repeat(noise, self.hold, axis=1), -1.0, 1.0)
            cands = jnp.concatenate([best[None], cands])
            scores = score(cands)
            top = jnp.argsort(-scores)[: self.elites]
            elite = cands[top]
            mean = elite.mean(0)
            knot_std = elite.reshape(self.elites, knots, self.hold, 2).std((0, 2))
            std = jnp.maximum(knot_std, 0.05)
            improved = scores[top[0]] > best_score
            best = jnp.where(improved, cands[top[0]], best)
            best_score = jnp.where(improved, scores[top[0]], best_score)
            return (mean, std, best, best_score), None

        std0 = jnp.full((knots, 2), self.noise_std)
        carry = (plan, std0, plan, -jnp.inf)
        (_, _, best, _), _ = jax.lax.scan(round_, carry, jax.random.split(key, self.iterations))
        return best

    def act(self, params, pstate: PlannerState, obs, key, env_state, env_params):
        k_search, k_next = jax.random.split(pstate.key)
        best = self.search(env_params, env_state, pstate.plan, k_search)
        shifted = jnp.concatenate([best[1:], best[-1:]])
        return best[0].astype(jnp.float32), PlannerState(plan=shifted, key=k_next)
