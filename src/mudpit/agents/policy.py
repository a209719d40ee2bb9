"""The policy interface every controller implements: learned agents and reference controllers alike.

A policy is a static definition plus a parameter pytree, as Brax's ``make_inference_fn(net)(params)``:
the definition is a frozen (hashable) object, so a jitted rollout can mark it static, while its
parameters (a learned agent's network weights; ``()`` for a reference controller) are an ordinary
argument, so one compiled rollout serves every checkpoint. Two pure, jittable methods:

* ``init(key) -> pstate``: its per-episode memory (any pytree; ``()`` for a memoryless policy);
* ``act(params, pstate, obs, key, env_state, env_params) -> (action, pstate)``: one normalised action
  a = (a_sw, a_vel) in [-1, 1]^2 (Eqs. 8-9) and the new memory.

Learned agents read only ``obs`` (the Eq. 7 observation); privileged reference controllers (the recovery
heuristic, a planner) may also read the environment's state and params: a site engineer sees the pit.
Either way the action goes through the same mapping, filter and simulator, so every controller is
scored by the same MDP. Because ``act`` is pure, ``jax.vmap`` runs one policy over many environments and
``jax.lax.scan`` over an episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import jax


class Policy(Protocol):
    def init(self, key: jax.Array) -> Any: ...

    def act(
        self, params: Any, pstate: Any, obs: jax.Array, key: jax.Array, env_state, env_params
    ) -> tuple[jax.Array, Any]: ...


@dataclass(frozen=True)
class RandomPolicy:
    """Uniform random actions on [-1, 1]^2, independent at every step (the floor of every table)."""

    def init(self, key: jax.Array) -> tuple:
        return ()

    def act(self, params, pstate, obs, key, env_state=None, env_params=None):
        return jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0), pstate
