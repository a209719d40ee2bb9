"""Gymnasium front doors to the functional environment: ``MudPitEscape-v0``.

* :class:`MudPitEscapeEnv` - one environment, ``gymnasium.make("MudPitEscape-v0", scenario_set="train",
  ...)``; every keyword that is an :class:`~mudpit.env.config.EnvConfig` field overrides that
  coefficient (``k_term=100.0``), anything else is refused with the valid names.
* :class:`MudPitEscapeVectorEnv` - ``gymnasium.make_vec("MudPitEscape-v0", num_envs=N)``: N environments
  in *one* vmapped, jitted step of the JAX environment (not N Python copies), with gymnax's same-step
  auto-reset (``AutoresetMode.SAME_STEP``: a finished environment returns the first observation of its
  next episode; its last observation and step info are in ``infos["final_obs"]`` and
  ``infos["final_info"]``, as Gymnasium's own vector environments give them).

Both take the scenarios as :class:`~mudpit.env.functional.MudPitEnv` does: ``scenario_set``,
``scenario_ids``, or ``scenarios`` for the user's own pits (a CSV path or Scenario objects,
``gymnasium.make("MudPitEscape-v0", scenarios="pits.csv")``; see :mod:`mudpit.env.pits`).

Both run exactly the functional step (:func:`mudpit.env.functional.step_to`), so they produce the same
numbers as the JAX API. Unlike the functional API, which flags a NaN or mis-shaped action and ends the
episode as a failure (a jitted training loop must never raise), these adapters raise ``ValueError`` on
such an action before it reaches the simulator. Finite actions outside [-1, 1] are clipped into the
box, as the action mapping documents (Gaussian policies sample outside it). Stepping an episode that has
ended (or none yet) raises Gymnasium's ``ResetNeeded``, as its ``OrderEnforcing`` wrapper does before the
first reset: a stale state would pay its terminal reward again.

A reset refused for a bad option changes nothing (the options are checked before the RNG is seeded), and
leaves the environment usable through ``gymnasium.make``'s ``PassiveEnvChecker`` too. Gymnasium 1.x's
checker marks its first reset as checked *before* it runs it, so when that reset raises, the checker
holds no reset data and every later first ``step`` fails with a ``TypeError`` inside the checker, even
after a good reset. :func:`_recover_failed_first_reset` patches the checker's ``reset``, for this
package's environment only, so that a first reset that raised counts as not yet checked: the next one
is checked as the first.

``terminated`` and ``truncated`` are the functional step's own flags, so the timeout semantics of
``EnvConfig.timeout`` reach Gymnasium users unchanged: by default a timeout is ``terminated`` (the
paper's failure with -k_term); with ``timeout="truncate"`` it is ``truncated``, which Stable-Baselines3
turns into ``info["TimeLimit.truncated"]`` and bootstraps.
"""

from __future__ import annotations

import functools
from typing import ClassVar

import gymnasium
import jax
import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mudpit import ENV_ID
from mudpit.env.config import EnvConfig
from mudpit.env.functional import (
    HEADING_SAMPLES,
    EnvParams,
    MudPitEnv,
    config_from_kwargs,
    machine_points,
    reset_to,
    step_to,
)
from mudpit.env.observation import observation_dim, observation_low
from mudpit.env.render import render_rgb
from mudpit.vehicle.params import VehicleParams
from mudpit.vehicle.presets import DEFAULT_VEHICLE

RESET_OPTIONS = ("scenario", "heading_index")

# Module-level jits: every environment instance with the same bank shapes shares one executable.
_reset = jax.jit(reset_to)
_step = jax.jit(step_to)


def _spaces(cfg: EnvConfig):
    obs = gymnasium.spaces.Box(
        low=np.asarray(observation_low(cfg), np.float32),
        high=np.ones(observation_dim(cfg), np.float32),
        dtype=np.float32,
    )
    act = gymnasium.spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)
    return obs, act


def _checked_actions(actions, shape: tuple[int, ...]) -> np.ndarray:
    """The action(s) as float32, or ``ValueError`` for a wrong shape or a non-finite entry."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"action must be numeric with shape {shape}, got {actions!r}") from err
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} (a_sw, a_vel), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {a.tolist()}")
    return a.astype(np.float32)


def _scalar_info(info: dict) -> dict:
    """JAX scalars to plain Python numbers (bool, int, float); drops the vector ``final_obs``."""
    out = {}
    for key, value in info.items():
        if key == "final_obs":
            continue
        v = np.asarray(value)
        out[key] = bool(v) if v.dtype == bool else int(v) if np.issubdtype(v.dtype, np.integer) else float(v)
    return out


def _build(scenario_set, scenario_ids, scenarios, config, vehicle, heading_samples, overrides):
    cfg = config_from_kwargs(config, **overrides)
    env = MudPitEnv(scenario_set, cfg, vehicle, scenario_ids, heading_samples, scenarios)
    return env, env.default_params


def _checked_reset_options(options: dict | None) -> dict:
    options = dict(options or {})
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; valid options: {', '.join(RESET_OPTIONS)}")
    return options


def _recover_failed_first_reset() -> None:
    """Make Gymnasium's ``PassiveEnvChecker`` treat a first reset of a :class:`MudPitEscapeEnv` that
    raised as not done (module docstring). Idempotent; a Gymnasium whose checker lacks the
    ``checked_reset`` flag is left alone."""
    checker = gymnasium.wrappers.PassiveEnvChecker
    if getattr(checker.reset, "_mudpit_recovers_failed_reset", False):
        return
    original = checker.reset

    @functools.wraps(original)
    def reset(self, *, seed=None, options=None):
        first = getattr(self, "checked_reset", None) is False
        try:
            return original(self, seed=seed, options=options)
        except BaseException:
            if first and isinstance(self.unwrapped, MudPitEscapeEnv):
                self.checked_reset = False  # it checked nothing: the next reset is the first
            raise

    reset._mudpit_recovers_failed_reset = True
    checker.reset = reset


class MudPitEscapeEnv(gymnasium.Env):
    """One mud-pit escape episode at a time (Gymnasium API).

    ``reset(seed, options)``: ``options={"scenario": id_or_index, "heading_index": k}`` picks the start
    (default: drawn uniformly from the bank with the env's RNG). ``info`` of each step holds every reward
    term, D_t, D*_t, mu_eff, climb height, adhesion zone and the success/failure/truncation flags
    (see :func:`mudpit.env.functional.step_to`). Once a step returns ``terminated`` or ``truncated``, the
    next ``step`` raises ``ResetNeeded`` until ``reset``.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario_set: str | None = None,
        scenario_ids=None,
        render_mode: str | None = None,
        config: EnvConfig | None = None,
        vehicle: VehicleParams = DEFAULT_VEHICLE,
        heading_samples: int = HEADING_SAMPLES,
        scenarios=None,
        **config_overrides,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        self.render_mode = render_mode
        self._env, self.env_params = _build(
            scenario_set, scenario_ids, scenarios, config, vehicle, heading_samples, config_overrides
        )
        self.observation_space, self.action_space = _spaces(self.env_params.config)
        self.state = None
        # Why the episode can take no step: before the first reset, or how it ended (None while it runs).
        self._reset_needed: str | None = "no episode has begun"
        self._path: list[np.ndarray] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        options = _checked_reset_options(options)
        p = self.env_params
        # every option is checked before the RNG is seeded or drawn: a refused reset changes nothing
        chosen, heading = options.get("scenario"), options.get("heading_index")
        if chosen is not None:
            _scenario_index(p, chosen, None)
        if heading is not None and not (
            isinstance(heading, (int, np.integer))
            and not isinstance(heading, bool)
            and 0 <= heading < p.n_headings
        ):
            raise ValueError(f"heading_index must be an integer in [0, {p.n_headings}), got {heading!r}")
        super().reset(seed=seed)
        scenario = _scenario_index(p, chosen, self.np_random)
        if heading is None:
            heading = int(self.np_random.integers(p.n_headings))
        obs, self.state = _reset(p, scenario, int(heading))
        self._reset_needed = None
        self._path = [np.asarray(self.state.sensors.drum_pos[:2])]
        info = {"scenario": scenario, "scenario_id": p.scenario_ids[scenario]}
        return np.asarray(obs), info

    def step(self, action):
        if self._reset_needed is not None:
            raise ResetNeeded(f"{self._reset_needed}: call reset() before step()")
        a = _checked_actions(action, (2,))
        obs, self.state, reward, info = _step(self.env_params, self.state, a)
        self._path.append(np.asarray(self.state.sensors.drum_pos[:2]))
        info = _scalar_info(info)
        if info["terminated"] or info["truncated"]:
            how = "terminated" if info["terminated"] else "truncated"
            self._reset_needed = f"the episode has ended ({how})"
        return np.asarray(obs), float(reward), info["terminated"], info["truncated"], info

    def render(self):
        if self.render_mode != "rgb_array" or self.state is None:
            return None
        s = self.env_params.bank.scenarios[int(self.state.scenario)]
        points = jax.tree.map(np.asarray, machine_points(self.env_params.vehicle, self.state.vehicle))
        title = f"{s.id}  t = {int(self.state.time) * self.env_params.config.dt:.1f} s"
        return render_rgb(s.a_m, s.b_m, s.depth, points, np.asarray(self._path), title)


def _scenario_index(env_params: EnvParams, choice, rng) -> int:
    """A reset option (id, index or None = random) as a bank index; bad choices raise ``ValueError``."""
    n = env_params.n_scenarios
    if choice is None:
        return int(rng.integers(n))
    if isinstance(choice, str):
        return env_params.bank.index_of(choice)
    if isinstance(choice, (int, np.integer)) and not isinstance(choice, bool) and 0 <= choice < n:
        return int(choice)
    raise ValueError(f"scenario must be a scenario id or an index in [0, {n}), got {choice!r}")


@functools.partial(jax.jit, static_argnames=("env", "num_envs"))
def _vector_reset(env: MudPitEnv, num_envs: int, key, env_params: EnvParams):
    key, sub = jax.random.split(key)
    obs, state = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(sub, num_envs), env_params)
    return key, obs, state


@jax.jit
def _vector_reset_to(env_params: EnvParams, scenarios, headings):
    return jax.vmap(reset_to, in_axes=(None, 0, 0))(env_params, scenarios, headings)


@functools.partial(jax.jit, static_argnames=("env", "num_envs"))
def _vector_step(env: MudPitEnv, num_envs: int, key, state, actions, env_params: EnvParams):
    key, sub = jax.random.split(key)
    keys = jax.random.split(sub, num_envs)
    obs, state, reward, done, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
        keys, state, actions, env_params
    )
    return key, obs, state, reward, done, info


class MudPitEscapeVectorEnv(VectorEnv):
    """``num_envs`` environments stepped by one vmapped, jitted JAX call (same-step auto-reset).

    ``reset(seed, options)``: ``options={"scenario": id_or_index or a list of num_envs of them,
    "heading_index": k or a list}`` starts every environment deterministically; without options the
    starts are drawn from the JAX key (seeded by ``seed``). Episodes that end are restarted in the same
    step on a randomly drawn scenario, gymnax-style. ``infos`` follows Gymnasium's convention for
    ``AutoresetMode.SAME_STEP`` (its ``SyncVectorEnv``): every entry is an array over environments with a
    ``_key`` mask of the environments that have it. The entries of
    :func:`mudpit.env.functional.step_to` are there for the environments still running; for those that
    just finished, ``final_obs`` (an object array, None elsewhere) and ``final_info`` (a dict of such
    masked arrays) hold the last step, and ``scenario`` / ``scenario_id`` name the episode just begun.
    """

    metadata: ClassVar[dict] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario_set: str | None = None,
        scenario_ids=None,
        config: EnvConfig | None = None,
        vehicle: VehicleParams = DEFAULT_VEHICLE,
        heading_samples: int = HEADING_SAMPLES,
        scenarios=None,
        **config_overrides,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self._env, self.env_params = _build(
            scenario_set, scenario_ids, scenarios, config, vehicle, heading_samples, config_overrides
        )
        self.single_observation_space, self.single_action_space = _spaces(self.env_params.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.state = None
        self._key = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = _checked_reset_options(options)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self._key = jax.random.PRNGKey(seed)
        n, p = self.num_envs, self.env_params
        if options:
            scen = _per_env(options.get("scenario", 0), n, "scenario")
            scenarios = np.array([_scenario_index(p, c, self.np_random) for c in scen], np.int32)
            headings = np.array(_per_env(options.get("heading_index", 0), n, "heading_index"), np.int32)
            if not np.all((headings >= 0) & (headings < p.n_headings)):
                raise ValueError(f"heading_index must be in [0, {p.n_headings}), got {headings.tolist()}")
            obs, self.state = _vector_reset_to(p, scenarios, headings)
        else:
            self._key, obs, self.state = _vector_reset(self._env, n, self._key, p)
        return np.asarray(obs), _add_infos({}, self._reset_info(), np.ones(n, bool))

    def step(self, actions):
        if self.state is None:
            raise ResetNeeded("no episode has begun: call reset() before step()")
        a = _checked_actions(actions, (self.num_envs, 2))
        self._key, obs, self.state, reward, done, info = _vector_step(
            self._env, self.num_envs, self._key, self.state, a, self.env_params
        )
        info = {k: np.asarray(v) for k, v in info.items()}
        done = np.asarray(done)
        final_obs = info.pop("final_obs")
        infos = _add_infos({}, info, ~done)
        if done.any():
            final = {"final_obs": _object_rows(final_obs, done), "final_info": info}
            infos = _add_infos(_add_infos(infos, final, done), self._reset_info(), done)
        return np.asarray(obs), np.asarray(reward), info["terminated"], info["truncated"], infos

    def _reset_info(self) -> dict:
        """What a reset tells of each environment's new episode (the single env's reset info, batched)."""
        scenario = np.asarray(self.state.scenario)
        ids = np.array([self.env_params.scenario_ids[i] for i in scenario], object)
        return {"scenario": scenario, "scenario_id": ids}


def _object_rows(rows, where: np.ndarray) -> np.ndarray:
    """A 1-D object array with ``rows[i]`` where ``where[i]`` is True and None elsewhere (Gymnasium's form
    of ``final_obs``; ``np.array`` of equal-shaped rows would make a 2-D array instead)."""
    out = np.full(len(where), None, object)
    for i in np.flatnonzero(where):
        out[i] = rows[i]
    return out


def _add_infos(infos: dict, new: dict, where: np.ndarray) -> dict:
    """``infos`` with the entries of ``new`` (arrays over environments, or dicts of them) taken at the
    environments ``where`` is True, each ``_key`` mask widened by them: Gymnasium's
    ``VectorEnv._add_info`` for all environments at once. Where no environment gave an entry, it is 0
    (None in object arrays), as there."""
    out = dict(infos)
    for key, value in new.items():
        if isinstance(value, dict):
            out[key] = _add_infos(infos.get(key, {}), value, where)
        else:
            empty = np.full_like(value, None) if value.dtype == object else np.zeros_like(value)
            out[key] = np.where(where, value, infos.get(key, empty))
        out[f"_{key}"] = infos.get(f"_{key}", np.zeros_like(where)) | where
    return out


def _per_env(value, n: int, name: str) -> list:
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != n:
            raise ValueError(f"reset option {name!r} must be one value or a list of num_envs = {n}")
        return list(value)
    return [value] * n


_recover_failed_first_reset()

__all__ = ["ENV_ID", "MudPitEscapeEnv", "MudPitEscapeVectorEnv"]
