"""The mud-pit escape MDP as a functional JAX environment with the gymnax interface (Section 3.1).

:class:`MudPitEnv` subclasses gymnax 0.0.9's ``Environment``: explicit :class:`EnvState` and
:class:`EnvParams` pytrees, ``reset(key, params)`` and ``step(key, state, action, params)`` with gymnax's
auto-reset, ``observation_space`` / ``action_space`` as gymnax ``Box`` spaces. So jitted libraries (rejax,
PureJaxRL) run on it unchanged, and ``jax.vmap(env.step, in_axes=(0, 0, 0, None))`` steps thousands of
environments at once. gymnax 0.0.9 is pinned on purpose: its ``step`` returns the 5-tuple
``(obs, state, reward, done, info)`` that rejax 0.1.3 expects (gymnax 1.0 changed it).

The pieces live by concern: :mod:`mudpit.env.params` resolves the scenarios and builds the params
(bank, settled starts), :mod:`mudpit.env.mdp` is the step itself (:func:`reset_to`, :func:`step_to`, the
one outcome rule), :mod:`mudpit.env.pits` reads and checks users' own pits; this module only adapts the
first two to gymnax and re-exports them, so ``from mudpit.env.functional import ...`` of any of them
keeps working.

Timeouts. ``done`` is ``terminated | truncated``, as gymnax and its auto-reset need. With the default
``EnvConfig(timeout="terminate")`` a timeout is a termination, so ``done``, ``info["discount"]`` (0) and
``env.discount`` agree on it. With ``timeout="truncate"`` ``info["truncated"]`` is True and
``info["discount"]`` 1 at T_max, but ``done`` is still True: a learner that computes its targets with
``1 - done`` (rejax 0.1.3's PPO and SAC, PureJaxRL) treats the time limit as terminal and sees a
penalty-free end there; to bootstrap it, read ``info["discount"]`` (or ``info["truncated"]``).

Pass ``params`` explicitly (as rejax and PureJaxRL do); gymnax's ``params=None`` fallback would capture
the scenario bank in the executable.

The auto-reset is gymnax's with one difference inside the state: an environment that resets keeps its
rut map and starts a new epoch of it (:func:`reset_to` with ``previous``), where gymnax's would choose
between two maps leaf by leaf, copying 158 kB per environment at every step. What ``step`` returns is
what gymnax's would: the reset's observation and a state on virgin soil.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from gymnax.environments import environment, spaces

from mudpit import ENV_ID
from mudpit.env.config import EnvConfig
from mudpit.env.mdp import (
    ZONES,
    EnvState,
    MachinePoints,
    Measurements,
    Outcome,
    machine_points,
    measure,
    observation,
    outcome,
    reset_to,
    select_state,
    step_to,
)
from mudpit.env.observation import observation_dim, observation_low, stacked_frames
from mudpit.env.params import (
    HEADING_SAMPLES,
    EnvParams,
    config_from_kwargs,
    heading_offsets,
    make_params,
    resolve_scenarios,
)
from mudpit.vehicle.params import VehicleParams
from mudpit.vehicle.presets import DEFAULT_VEHICLE

__all__ = [
    "HEADING_SAMPLES",
    "ZONES",
    "EnvParams",
    "EnvState",
    "MachinePoints",
    "Measurements",
    "MudPitEnv",
    "Outcome",
    "config_from_kwargs",
    "heading_offsets",
    "machine_points",
    "make_params",
    "measure",
    "observation",
    "outcome",
    "reset_to",
    "resolve_scenarios",
    "select_state",
    "step_to",
]


class MudPitEnv(environment.Environment):
    """The escape task over a scenario bank (gymnax 0.0.9 ``Environment``).

    >>> env = MudPitEnv("interp")              # or MudPitEnv(scenarios="pits.csv"): your own pits
    >>> params = env.default_params            # builds the bank and settles every start (once)
    >>> obs, state = env.reset(key, params)
    >>> obs, state, reward, done, info = env.step(key, state, action, params)

    ``scenario_set`` is ``train`` (the default), ``interp`` or ``extrap``; ``scenario_ids`` picks listed
    scenarios of them instead; ``scenarios`` runs the user's own pits, a CSV path or Scenario objects
    (:mod:`mudpit.env.pits`), checked against ``config``'s observation envelope and exclusive with the
    other two; ``config`` holds every MDP coefficient. Unknown names, bad pits and mixed choices raise
    ``ValueError`` saying what to give instead.
    """

    def __init__(
        self,
        scenario_set: str | None = None,
        config: EnvConfig = EnvConfig(),
        vehicle: VehicleParams = DEFAULT_VEHICLE,
        scenario_ids=None,
        heading_samples: int = HEADING_SAMPLES,
        scenarios=None,
    ):
        super().__init__()
        self.scenarios = resolve_scenarios(scenario_set, scenario_ids, scenarios, config)
        self.config = config
        self.vehicle = vehicle
        self.heading_samples = heading_samples
        self._params: EnvParams | None = None

    @property
    def default_params(self) -> EnvParams:
        if self._params is None:
            self._params = make_params(self.scenarios, self.config, self.vehicle, self.heading_samples)
        return self._params

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        return self._reset(key, params)

    def _reset(self, key: jax.Array, params: EnvParams, previous: EnvState | None = None):
        k_scenario, k_heading = jax.random.split(key)
        scenario = jax.random.randint(k_scenario, (), 0, params.n_scenarios)
        heading = jax.random.randint(k_heading, (), 0, params.n_headings)
        return reset_to(params, scenario, heading, previous)

    @partial(jax.jit, static_argnames=("self",))
    def step(self, key: jax.Array, state: EnvState, action, params: EnvParams | None = None):
        """gymnax's ``step`` with auto-reset (the same keys, outputs and ``done``), the reset onto the
        machine's own rut map (module docstring)."""
        params = self.default_params if params is None else params
        key_step, key_reset = jax.random.split(key)
        obs_st, state_st, reward, done, info = self.step_env(key_step, state, action, params)
        obs_re, state_re = self._reset(key_reset, params, previous=state_st)
        return jnp.where(done, obs_re, obs_st), select_state(done, state_re, state_st), reward, done, info

    def step_env(self, key: jax.Array, state: EnvState, action, params: EnvParams):
        obs, state, reward, info = step_to(params, state, action)
        return obs, state, reward, info["terminated"] | info["truncated"], info

    def get_obs(self, state: EnvState, params: EnvParams | None = None, key=None) -> jax.Array:
        params = self.default_params if params is None else params
        if state.history is not None:  # the stacked observation that step and reset returned
            return stacked_frames(state.history, state.history[0], params.config)
        m = measure(params, state.scenario, state.vehicle, state.sensors)
        return observation(params, state.sensors, m)[0]

    def is_terminal(self, state: EnvState, params: EnvParams) -> jax.Array:
        """Whether ``state`` ends its episode as a termination (:func:`outcome`, the rule the step uses):
        gymnax's ``discount`` is then 0 exactly where ``info["discount"]`` is."""
        m = measure(params, state.scenario, state.vehicle, state.sensors)
        return outcome(params.config, m, state.time, ~state.invalid_action).terminated

    @property
    def name(self) -> str:
        return ENV_ID

    @property
    def num_actions(self) -> int:
        return 2

    def action_space(self, params: EnvParams | None = None) -> spaces.Box:
        """a = (a_sw, a_vel) in [-1, 1]^2 (Eqs. 8-9)."""
        return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=jnp.float32)

    def observation_space(self, params: EnvParams | None = None) -> spaces.Box:
        """Eq. (7): six entries in [-1, 1], three in [0, 1] (the extended option adds six in [-1, 1]),
        once per frame of the history."""
        cfg = self.config if params is None else params.config
        low = jnp.asarray(observation_low(cfg), jnp.float32)
        return spaces.Box(low=low, high=1.0, shape=(observation_dim(cfg),), dtype=jnp.float32)
