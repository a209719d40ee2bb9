"""Scripted manoeuvres: what an operator tries first, as one policy with a parameter pytree per member.

Four ways out of a pit that an operator knows without any learning, and their combinations:

* **Straight climb** at a chosen throttle: steering held straight, a_vel constant. At full throttle
  this is the first thing an RL agent finds, so its success rate says how much of a scenario set is
  solved without learning.
* **Rocking**: forward for ``forward_steps``, reverse for ``reverse_steps``, repeated. Each reversal
  rolls the machine back down the wall it was stuck on, and the next forward phase meets that wall
  with the run-up the back wall gave it (an operator's way of building momentum in mud).
* **Turn toward the long axis, then climb**: pure-pursuit steering toward a point beyond the +x end
  of the long axis. The pit's wall is gentlest there (2 d / a_m at the rim, Eq. 2), at the price of
  the turn inside the pit.

The members differ only in their parameters (:class:`ManoeuvreParams`), so a whole family is one
stacked pytree and ``jax.vmap`` over it runs every member of the family through one compiled rollout
(:func:`family`). The controller is privileged in the way the recovery heuristic is: the turn reads
the pit's long-axis end and the machine's pose from the environment state. It drives through the
same normalised action (Eqs. 8-10) as every agent.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mudpit.agents.steering import pure_pursuit


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ManoeuvreParams:
    """One member of the family (leaves may carry a leading family axis)."""

    throttle: jax.Array  # forward a_vel in (0, 1] while climbing
    forward_steps: jax.Array  # int32: length of a forward phase; 0 means never reverse
    reverse_steps: jax.Array  # int32: length of a reverse phase (at full reverse speed)
    long_axis: jax.Array  # bool: steer for the +x end of the long axis instead of holding straight
    steer_amplitude: jax.Array  # amplitude of the steering oscillation (normalised action; 0: none)
    steer_period_s: jax.Array  # its period (s)


def manoeuvre(
    throttle=1.0, forward_steps=0, reverse_steps=0, long_axis=False, steer_amplitude=0.0, steer_period_s=1.0
) -> ManoeuvreParams:
    """One member; rocking needs both phase lengths positive, an oscillation an amplitude in [0, 1]
    and a positive period."""
    if not 0.0 < throttle <= 1.0:
        raise ValueError(f"throttle must lie in (0, 1], got {throttle}")
    if not 0.0 <= steer_amplitude <= 1.0 or not steer_period_s > 0.0:
        raise ValueError(
            f"a steering oscillation needs an amplitude in [0, 1] and a period > 0 s, got "
            f"{steer_amplitude} and {steer_period_s} s"
        )
    if forward_steps < 0 or reverse_steps < 0 or (forward_steps > 0) != (reverse_steps > 0):
        raise ValueError(
            f"rocking needs forward_steps > 0 and reverse_steps > 0 together (0 and 0: no rocking), "
            f"got {forward_steps} and {reverse_steps}"
        )
    return ManoeuvreParams(
        throttle=jnp.float32(throttle),
        forward_steps=jnp.int32(forward_steps),
        reverse_steps=jnp.int32(reverse_steps),
        long_axis=jnp.bool_(long_axis),
        steer_amplitude=jnp.float32(steer_amplitude),
        steer_period_s=jnp.float32(steer_period_s),
    )


def _oscillations(prefix: str, amplitudes, periods_s, **kwargs) -> tuple[tuple[str, ManoeuvreParams], ...]:
    return tuple(
        (f"{prefix}-{a:g}/{p:g}s", manoeuvre(steer_amplitude=a, steer_period_s=p, **kwargs))
        for a in amplitudes
        for p in periods_s
    )


#: The family the calibration and the ceiling use: (name, member). Throttles 0.4-1.0 span a crawl
#: (2.4 km/h at V_max,f 6 km/h, the paper's 2.5 km/h validation speed) to full speed. Rocking phases:
#: 4 s forward is time to reach a wall and stall on it, 1.5-2 s of reverse rolls back about a metre.
#: Oscillations: amplitudes 0.3 / 0.6 / 1 of the steering range (1 sweeps lock to lock through the
#: command filter), periods 1-8 s (1 s is about the articulation's fastest swing at the filter's 0.3-s
#: lag, 8 s a slow, wide weave), at full and at 0.7 throttle; while rocking and after the long-axis
#: turn the slower, wider half of the grid, which is where the open-loop sweep found the gain.
FAMILY: tuple[tuple[str, ManoeuvreParams], ...] = (
    ("straight-1.0", manoeuvre(1.0)),
    ("straight-0.7", manoeuvre(0.7)),
    ("straight-0.4", manoeuvre(0.4)),
    ("rock-1.0-40/15", manoeuvre(1.0, 40, 15)),
    ("rock-0.7-40/20", manoeuvre(0.7, 40, 20)),
    ("long-axis-1.0", manoeuvre(1.0, long_axis=True)),
    ("long-axis-0.6", manoeuvre(0.6, long_axis=True)),
    ("long-axis-rock-1.0-50/15", manoeuvre(1.0, 50, 15, long_axis=True)),
    *_oscillations("osc-1.0", (0.3, 0.6, 1.0), (1.0, 2.0, 4.0, 8.0), throttle=1.0),
    *_oscillations("osc-0.7", (0.3, 0.6, 1.0), (1.0, 2.0, 4.0, 8.0), throttle=0.7),
    *_oscillations("rock-osc-1.0-40/15", (0.6, 1.0), (4.0, 8.0), forward_steps=40, reverse_steps=15),
    *_oscillations("long-axis-osc-1.0", (0.3, 0.6), (4.0, 8.0), long_axis=True),
)
FAMILY_NAMES = tuple(name for name, _ in FAMILY)


def family(names=None) -> ManoeuvreParams:
    """The listed members of :data:`FAMILY` (all by default) stacked along a leading axis."""
    names = FAMILY_NAMES if names is None else tuple(names)
    unknown = [n for n in names if n not in FAMILY_NAMES]
    if unknown or not names:
        raise ValueError(f"unknown manoeuvre(s) {unknown}; valid: {', '.join(FAMILY_NAMES)}")
    members = [dict(FAMILY)[n] for n in names]
    return jax.tree.map(lambda *x: jnp.stack(x), *members)


@dataclass(frozen=True)
class ScriptedManoeuvre:
    """The policy that plays a :class:`ManoeuvreParams` (its params pytree); memory: the step count."""

    target_margin_m: float = 2.0  # aim this far beyond the rim, so the heading stays radial to the end
    steer_gain: float = 2.0  # articulation reference per radian of heading error (full lock at ~15 deg)

    def init(self, key: jax.Array) -> jax.Array:
        return jnp.int32(0)

    def act(self, params: ManoeuvreParams, pstate, obs, key, env_state, env_params):
        t = pstate
        cycle = jnp.maximum(params.forward_steps + params.reverse_steps, 1)
        rocking = params.forward_steps > 0
        reversing = rocking & (t % cycle >= params.forward_steps)

        i, sens = env_state.scenario, env_state.sensors
        target = jnp.stack([env_params.bank.a_m[i] + self.target_margin_m, 0.0])
        pursuit = pure_pursuit(target, sens.drum_pos[:2], sens.yaw, self.steer_gain, env_params)
        # Reversing on the opposite lock keeps the heading turning toward the target (three-point turn).
        a_sw = jnp.where(params.long_axis, jnp.where(reversing, -pursuit, pursuit), 0.0)
        phase = 2.0 * jnp.pi * t.astype(jnp.float32) * env_params.config.dt / params.steer_period_s
        wiggle = jnp.where(reversing, 0.0, params.steer_amplitude * jnp.sin(phase))
        a_sw = jnp.clip(a_sw + wiggle, -1.0, 1.0)
        a_vel = jnp.where(reversing, -1.0, params.throttle)
        return jnp.stack([a_sw, a_vel]).astype(jnp.float32), t + 1


@dataclass(frozen=True)
class RecordedActions:
    """Plays back an action sequence recorded per scenario, open loop; memory: the step count.

    Its params are the actions, (scenarios of the bank, steps, 2): what another controller did in each
    pit from the same settled start, so that what a learned policy reached enters the ceiling as the
    action sequence that reached it (the environment is deterministic from a start). Past the recorded
    steps it holds the last action.
    """

    def init(self, key: jax.Array) -> jax.Array:
        return jnp.int32(0)

    def act(self, actions: jax.Array, pstate, obs, key, env_state, env_params):
        t = jnp.minimum(pstate, actions.shape[1] - 1)
        return actions[env_state.scenario, t].astype(jnp.float32), pstate + 1
