"""The observation of Eq. (7) and its normalisation (Section 3.1.1).

s_t = [v_x1, v_y1, omega_z1, delta, r_s, phi_s, mu_eff, g_c, h_sink], normalised as the paper says:

* symmetric scaling to [-1, 1] by the theoretical bounds: v_x1, v_y1 (speed bound), omega_z1 (yaw-rate
  bound), delta (the simulator's articulation stop, read from its ``VehicleParams``), phi_s (pi); r_s
  "with respect to the maximum radial distance over all scenarios", read as the affine map of
  [0, r_max] onto [-1, 1] (r_s >= 0, so x / r_max would only fill [0, 1], which is not the range the
  paper names);
* min-max scaling to [0, 1]: mu_eff over [mu_min - A_perlin, mu_max + A_perlin] (the nominal extrema of
  the training set widened by the field's perturbation bound), g_c over [0, g_c_max] with g_c_max the
  steepest wall of all scenarios, and h_sink over [0, deepest pit of all scenario sets].

h_sink is the drum's depth below the rim level (0 outside the pit, d at the bottom), so the
climb height is d - h_sink.

Values outside their bounds are clipped, for a stated reason: the observation goes to a network (and,
on a robot, from real sensors), and it must stay in the input range the network was trained on. The
clip is never silent: :func:`observe` also returns a flag that is True when any raw value was out of
range or non-finite (non-finite values, NaN and +-inf, are replaced by 0).

The bounds are one :class:`ObservationBounds` for every scenario set, train and test alike, so a
policy sees the same scaling in training and evaluation; :func:`scenario_observation_bounds` derives it
from the scenario sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mudpit.env.config import EnvConfig
from mudpit.vehicle.params import VehicleParams
from mudpit.vehicle.presets import DEFAULT_VEHICLE

#: Tolerance of the out-of-range flag, in normalised units: float32 rounding of a value exactly on a
#: bound (phi_s = pi, say) must not raise the flag.
_FLAG_TOL = 1e-6

PAPER_OBS_DIM = 9
EXTENDED_OBS_DIM = 15
#: Lower end of each normalised entry (every upper end is 1): six symmetric [-1, 1] entries and three
#: min-max [0, 1] entries for Eq. (7); the six extended entries are all symmetric.
PAPER_OBS_LOW = (-1.0,) * 6 + (0.0,) * 3
EXTENDED_OBS_LOW = PAPER_OBS_LOW + (-1.0,) * 6


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ObservationInputs:
    """Raw, unnormalised quantities of Eq. (7) (SI units, radians)."""

    v_x1_mps: jax.Array  # drum-CG longitudinal velocity (front-frame axes)
    v_y1_mps: jax.Array  # drum-CG lateral velocity
    omega_z1_radps: jax.Array  # front-frame yaw rate
    delta_rad: jax.Array  # articulation angle
    r_s_m: jax.Array  # horizontal distance drum CG -> pit-bottom centre
    phi_s_rad: jax.Array  # azimuth of the drum CG, atan2(x, y), in (-pi, pi]
    mu_eff: jax.Array  # effective adhesion over the drum's contact patch
    g_c: jax.Array  # local slope magnitude |grad z| under the drum
    h_sink_m: jax.Array  # drum depth below the rim level: 0 outside the pit, d at the bottom


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ExtendedInputs:
    """Extra quantities of the optional extended observation (never the default).

    Chosen because they are what an operator feels and what the 9-D state hides: whether the machine
    points up the wall (the radial progress direction), how it is tilted (rollover margin), and whether
    the drum and tyres are spinning (traction lost before progress shows it).
    """

    heading_rel_rad: jax.Array  # front-frame heading minus the outward radial direction phi_s
    pitch_rad: jax.Array  # front-frame pitch, nose up positive
    roll_rad: jax.Array  # front-frame roll
    drum_slip: jax.Array  # longitudinal slip of the drum, in [-1, 1]
    rear_slip: jax.Array  # mean longitudinal slip of the rear wheels, in [-1, 1]
    drum_side_slip_rad: jax.Array  # drum-CG side-slip angle atan2(v_y1, v_x1), in (-pi, pi]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ObservationBounds:
    """Normalisation bounds (SI units, radians). Leaves are floats or 0-d arrays."""

    v_max_mps: float  # |v_x1|, |v_y1| bound
    omega_max_radps: float  # |omega_z1| bound
    delta_max_rad: float  # articulation stop
    r_max_m: float  # largest radial distance of all scenarios
    mu_lo: float  # min-max range of mu_eff
    mu_hi: float
    g_c_max: float  # steepest slope of all scenarios
    h_sink_max_m: float  # deepest pit of all scenarios
    tilt_max_rad: float  # extended only: pitch/roll bound (the rollover limit)

    @staticmethod
    def from_config(
        cfg: EnvConfig,
        r_max_m: float,
        g_c_max: float,
        h_sink_max_m: float,
        vehicle: VehicleParams = DEFAULT_VEHICLE,
    ):
        """Bounds from the config, the vehicle's articulation stop and the three scenario-set extrema."""
        for name, value in (("r_max_m", r_max_m), ("g_c_max", g_c_max), ("h_sink_max_m", h_sink_max_m)):
            if not value > 0.0:
                raise ValueError(f"ObservationBounds.{name} must be > 0, got {value!r}")
        return ObservationBounds(
            v_max_mps=cfg.obs_speed_margin * cfg.v_max_mps,
            omega_max_radps=cfg.obs_yaw_rate_bound_radps,
            delta_max_rad=float(vehicle.steering.articulation_limit_rad),
            r_max_m=float(r_max_m),
            mu_lo=cfg.mu_min - cfg.a_perlin,
            mu_hi=cfg.mu_max + cfg.a_perlin,
            g_c_max=float(g_c_max),
            h_sink_max_m=float(h_sink_max_m),
            tilt_max_rad=cfg.rollover_limit_rad,
        )


def scenario_observation_bounds(
    cfg: EnvConfig, scenarios=None, vehicle: VehicleParams = DEFAULT_VEHICLE
) -> ObservationBounds:
    """The bounds the environment uses: extrema over ``scenarios`` (default: train + interp + extrap).

    * r_max = the largest rim semi-axis (the long one, a_m; 5.49 m for the paper's sets, the train
      scenario mu 0.35 / d 0.96) + ``cfg.obs_r_margin_m``; with ``success_mode = "whole_machine"`` the
      drum drives on past the rim until the rear axle is out, so the wheelbase and a rear-wheel radius are
      added as well;
    * g_c_max = max 2 d / b_m (Eq. 2 at the rim on the short axis; 1.92 for d 0.96 / b_m 1.0);
    * h_sink_max = the deepest pit (1.00 m, in the extrapolation set).
    """
    if scenarios is None:
        from mudpit.terrain.scenarios import SET_NAMES, scenario_set  # scenario construction, not traced

        scenarios = [s for name in SET_NAMES for s in scenario_set(name)]
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenario_observation_bounds needs at least one scenario")
    margin = cfg.obs_r_margin_m
    if cfg.success_mode == "whole_machine":
        from mudpit.tables import REAR_WHEEL, WHEELBASE_M

        margin += WHEELBASE_M + REAR_WHEEL.radius_m
    return ObservationBounds.from_config(
        cfg,
        r_max_m=max(max(s.a_m, s.b_m) for s in scenarios) + margin,
        g_c_max=max(2.0 * s.depth / s.b_m for s in scenarios),
        h_sink_max_m=max(s.depth for s in scenarios),
        vehicle=vehicle,
    )


def _symmetric(x, bound):
    return x / bound


def _min_max(x, lo, hi):
    return (x - lo) / (hi - lo)


def _clip_and_flag(raw_norm: jax.Array, lo: jax.Array, hi: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Clip normalised values into [lo, hi] (NaN -> 0); flag any that were outside or non-finite."""
    finite = jnp.isfinite(raw_norm)
    outside = (raw_norm < lo - _FLAG_TOL) | (raw_norm > hi + _FLAG_TOL)
    flag = jnp.any(outside | ~finite, axis=-1)
    # NaN and +-inf alike become 0 (then the flag is set): a reading that is not a number says nothing
    # about the true value, and 0 is a value every entry can take, whatever its range.
    clean = jnp.where(finite, raw_norm, 0.0)
    return jnp.clip(clean, lo, hi), flag


def _paper_columns(raw: ObservationInputs, b: ObservationBounds):
    cols = [
        _symmetric(raw.v_x1_mps, b.v_max_mps),
        _symmetric(raw.v_y1_mps, b.v_max_mps),
        _symmetric(raw.omega_z1_radps, b.omega_max_radps),
        _symmetric(raw.delta_rad, b.delta_max_rad),
        2.0 * raw.r_s_m / b.r_max_m - 1.0,  # [0, r_max] -> [-1, 1]
        _symmetric(raw.phi_s_rad, math.pi),
        _min_max(raw.mu_eff, b.mu_lo, b.mu_hi),
        _min_max(raw.g_c, 0.0, b.g_c_max),
        _min_max(raw.h_sink_m, 0.0, b.h_sink_max_m),
    ]
    return cols


def _finish(cols, lo):
    x = jnp.stack(jnp.broadcast_arrays(*[jnp.asarray(c, dtype=jnp.result_type(float)) for c in cols]), -1)
    lo = jnp.asarray(lo, dtype=x.dtype)
    return _clip_and_flag(x, lo, jnp.ones_like(lo))


def observe(raw: ObservationInputs, bounds: ObservationBounds) -> tuple[jax.Array, jax.Array]:
    """The 9-D observation of Eq. (7): (obs[..., 9], out_of_range[...]).

    Order as Eq. (7): v_x1, v_y1, omega_z1, delta, r_s, phi_s in [-1, 1]; mu_eff, g_c, h_sink in [0, 1].
    ``out_of_range`` is True when any raw value lay outside its bound (then clipped) or was non-finite.
    """
    return _finish(_paper_columns(raw, bounds), PAPER_OBS_LOW)


def observe_extended(
    raw: ObservationInputs, extra: ExtendedInputs, bounds: ObservationBounds
) -> tuple[jax.Array, jax.Array]:
    """The optional 15-D observation: Eq. (7) followed by six extra entries, all in [-1, 1].

    heading_rel / pi (wrapped to (-pi, pi] first, since it is a difference of angles), pitch and roll /
    the rollover limit, drum and rear longitudinal slips (already in [-1, 1]), drum side slip / pi.
    """
    cols = _paper_columns(raw, bounds)
    heading = jnp.arctan2(jnp.sin(extra.heading_rel_rad), jnp.cos(extra.heading_rel_rad))
    cols += [
        _symmetric(heading, math.pi),
        _symmetric(extra.pitch_rad, bounds.tilt_max_rad),
        _symmetric(extra.roll_rad, bounds.tilt_max_rad),
        extra.drum_slip,
        extra.rear_slip,
        _symmetric(extra.drum_side_slip_rad, math.pi),
    ]
    return _finish(cols, EXTENDED_OBS_LOW)


def frame_dim(cfg: EnvConfig) -> int:
    """Entries of one observation frame: Eq. (7)'s 9, or the extended option's 15."""
    return EXTENDED_OBS_DIM if cfg.observation == "extended" else PAPER_OBS_DIM


def observation_dim(cfg: EnvConfig) -> int:
    """Entries of the observation a policy sees: ``history_frames`` frames."""
    return frame_dim(cfg) * cfg.history_frames


def observation_low(cfg: EnvConfig) -> tuple[float, ...]:
    """Lower bound of every entry of the configured observation (the upper bound is 1 throughout)."""
    frame = EXTENDED_OBS_LOW if cfg.observation == "extended" else PAPER_OBS_LOW
    return frame * cfg.history_frames


def start_history(frame: jax.Array, cfg: EnvConfig) -> jax.Array | None:
    """The history at a reset: ``history_length`` copies of the reset's frame (None without history)."""
    if cfg.history_frames == 1:
        return None
    return jnp.broadcast_to(frame, (cfg.history_length, *frame.shape))


def push_frame(history: jax.Array | None, frame: jax.Array) -> jax.Array | None:
    """The history with ``frame`` in front and its oldest frame dropped (None stays None)."""
    if history is None:
        return None
    return jnp.concatenate([frame[None], history[:-1]], axis=0)


def stacked_frames(history: jax.Array | None, frame: jax.Array, cfg: EnvConfig) -> jax.Array:
    """What the policy sees: ``frame`` alone, or every ``history_stride``-th frame of the history,
    newest first, in one vector (frame-major: entries 0..k-1 are the newest frame)."""
    if history is None:
        return frame
    return history[:: cfg.history_stride].reshape(-1)


def build_observation(
    cfg: EnvConfig, raw: ObservationInputs, bounds: ObservationBounds, extra: ExtendedInputs | None = None
) -> tuple[jax.Array, jax.Array]:
    """Dispatch on ``cfg.observation`` (a static choice): :func:`observe` or :func:`observe_extended`."""
    if cfg.observation == "paper":
        return observe(raw, bounds)
    if extra is None:
        raise ValueError('EnvConfig.observation = "extended" needs the ExtendedInputs (extra=...)')
    return observe_extended(raw, extra, bounds)
