"""Every coefficient of the MDP (Section 3.1; SPEC section 4) in one frozen, validated config.

The paper names the coefficients of its action mapping (Eqs. 8-11) and of the TICR reward (Eqs. 12-27)
but prints almost none of their values (only rho_D = 0.9, A_perlin = 0.03, M_best(0) = 1.0 and
T_max = 256). Every other default below is ours, with its unit and its reason next to it.

Reward scale. The paper's Table 6 gives A.C.R. 428.8 at S.R. 70.8 % (TAMPO) and 251.8 at 43.8 % (DDPG)
on the interpolation set (b_m = 3 m). Read as S.R. * R_success + (1 - S.R.) * R_failure, those two
points give R_success ~ 620 and R_failure ~ -35 per episode. Our defaults land there: a successful
escape of a b_m = 3 m pit earns k_p * 3 m = 300 of progress (the progress sum telescopes to
k_p * (r_final - r_0), so it cannot be farmed by driving back and forth) + k_term = 200 + some R_TAE
events, minus small dense penalties; a failure that climbs half-way earns ~150 - 200 - the time cost.
The success/failure gap 2 k_term = 400 exceeds the progress reward of every pit with a rim within 4 m,
so finishing dominates, while the dense terms still move by several units per step.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields

SUCCESS_MODES = ("rim", "whole_machine")
OBSERVATION_MODES = ("paper", "extended")
#: How Eq. (11) is read; see :func:`mudpit.env.actions.filter_command`.
FILTER_FORMS = ("paper", "time_constant")


@dataclass(frozen=True)
class EnvConfig:
    """MDP coefficients. Angles in degrees where the name says ``_deg``, SI units otherwise.

    Construct with keywords, ``dataclasses.replace`` or :meth:`from_dict`; every construction is
    validated (``ValueError`` naming the field and its valid range or choices).
    """

    # ---- time ------------------------------------------------------------------------------------------
    dt: float = 0.1  # s, control step (SPEC 4); the physics sub-steps run inside it
    t_max: int = 256  # steps per episode (Table 5): 25.6 s

    # ---- action mapping, Eqs. (8)-(10) -----------------------------------------------------------------
    sw_max_deg: float = 1500.0  # SW_max: the +-1500 deg steering-wheel amplitude of the validation run
    # V_max,f: 6 km/h. A 20 t single-drum roller works at 2-6 km/h and climbs in its low range; the
    # paper's validation ran at 2.5 km/h. Faster than this is neither realistic nor safe in a mud pit.
    v_max_forward_mps: float = 1.667
    # V_max,b: 3.6 km/h. Reverse is slower on these machines (the operator looks back, the drum leads).
    v_max_reverse_mps: float = 1.0

    # ---- command filter, Eq. (11) ----------------------------------------------------------------------
    # T_f: 0.3 s, three control steps, about the lag of a hydrostatic drive / steering servo loop.
    # With dt = 0.1 s, k_A = dt/(T_f + dt) = 0.25.
    t_f: float = 0.3
    # "paper": filtered_t = k_A filtered_{t-1} + (1 - k_A) raw_t exactly as Eq. (11) prints it (weight
    # 0.75 on the new command); "time_constant": the conventional first-order lag with time constant
    # T_f, filtered_t = (1 - k_A) filtered_{t-1} + k_A raw_t. See actions.filter_command.
    filter_form: str = "paper"

    # ---- TICR dense terms, Eqs. (12)-(20) ---------------------------------------------------------------
    k_p: float = 100.0  # per metre of radial progress: 0.1 m per step at 1 m/s gives +10 per step
    # per m/s outside the speed band: standing still costs k_v * v_min_eff = 0.4 per step (~ -100 over a
    # stuck episode, a clear "no-progress" signal without swamping the terminal reward)
    k_v: float = 2.0
    # v_min_eff: 0.2 m/s (0.72 km/h); below it the roller is stalled or spinning in place, not advancing
    v_min_eff_mps: float = 0.2
    # v_max_base: 1.5 m/s (5.4 km/h), the highest speed we reward on the easiest terrain, just under
    # V_max,f so that the overspeed penalty can actually bind
    v_max_base_mps: float = 1.5
    # k_t: 0.6, so the hardest terrain (D* = 1) caps the band at 1.5 * 0.4 = 0.6 m/s, a cautious crawl
    k_t: float = 0.6
    # alpha_D / beta_D: adhesion and slope weighted equally; the paper gives no values
    alpha_d: float = 0.5
    beta_d: float = 0.5
    rho_d: float = 0.9  # Eq. (17), the paper's value
    # k_a: 0.5 per unit squared normalised change; a full steering reversal (about 1.5 after the filter)
    # costs ~1.1, a uniformly random policy ~0.3 per step, a smooth policy nearly 0
    k_a: float = 0.5
    # k_t,eff: 0.2 per step, 51 over a whole 256-step episode: "moderate" (Eq. 19), a tie-breaker that
    # prefers quick escapes, well below the progress and terminal terms
    k_t_eff: float = 0.2

    # ---- terrain-attribute exploration, Eqs. (21)-(25) --------------------------------------------------
    # k_mu: 50 per unit of relative adhesion above the record; a typical record break of 0.1-0.3 gives
    # 5-15, a handful per successful episode, comparable to a second of progress
    k_mu: float = 50.0
    a_perlin: float = 0.03  # A_perlin, Eq. (21): the paper's value (and the terrain layer's bound)
    # rho_mu: EMA weight on the previous smoothed adhesion, mu~_t = rho mu~_{t-1} + (1 - rho) mu_eff_t.
    # 0.7 is a 0.33 s time constant: it removes step-to-step contact jitter but follows a patch change
    # within a few steps (at 1 m/s the drum crosses a 0.1 m terrain cell per step)
    rho_mu: float = 0.7
    # T_win: 10 steps = 1 s, 25 windows per episode; long enough for a climb of >= eps_h to show
    t_win: int = 10
    # eta_mu: 0.9 per window. With M_best(0) = 1 the record sits at 0.9^k after k windows, so the
    # threshold 0.9^k + delta_mu is 0.70 after 4 s, 0.40 after 10 s: the decay is slow enough to keep
    # the bonus rare and fast enough that it can fire within a 25.6 s episode (0.95 would hold the
    # threshold above 0.5 for 15 s)
    eta_mu: float = 0.9
    # delta_mu: 0.05 in units of A_perlin (0.0015 in adhesion), above contact-patch jitter, far below
    # the field's +-1 range
    delta_mu: float = 0.05
    # eps_h: 2 cm of climb per window; more than sinkage jitter of a stationary drum, less than any
    # real climb (0.1 m/s up a 20 % slope gives 2 cm/s)
    eps_h_m: float = 0.02

    # ---- terminal, Eq. (26) -----------------------------------------------------------------------------
    k_term: float = 200.0  # +k_term on success, -k_term on failure or timeout; see the module docstring

    # ---- normalisation extrema --------------------------------------------------------------------------
    mu_min: float = 0.35  # global extrema of the nominal adhesion in the training set (S_mu), Eq. (16)
    mu_max: float = 0.70

    # ---- episode set-up and termination -----------------------------------------------------------------
    heading_noise_rad: float = 0.0  # std of the initial heading noise; 0 for test sets (SPEC 4)
    # Roll or pitch of either frame beyond 30 deg ends the episode as a failure. The static tip-over
    # angle from Tables 1/3 is about atan(0.99 m half-track / 0.85 m CG height) = 49 deg; 30 deg keeps a
    # margin for dynamics, and it is far above what the pits ask (the 3.18 m wheelbase bridges the
    # bowl; the steepest grid pit, d 0.96 / b_m 1.0, pitches the frame by about 17 deg).
    rollover_limit_deg: float = 30.0
    success_mode: str = "rim"  # "rim": drum ground point leaves the rim ellipse; "whole_machine": all out
    observation: str = "paper"  # "paper": the 9-D Eq. (7); "extended": adds heading, tilt and slips

    # ---- observation bounds (Section 3.1.1 "theoretical bounds") ----------------------------------------
    # (the articulation bound is the simulator's own stop, VehicleParams.steering.articulation_limit_rad,
    # read from the vehicle model so that the two can never disagree)
    # speed bound = margin * max(V_max,f, V_max,b): slides and overshoot can exceed the command a little
    obs_speed_margin: float = 1.5
    # yaw-rate bound, rad/s: v sin(delta)/(L_f cos(delta) + L_r) at 1.67 m/s and 38 deg is 0.36 rad/s,
    # plus articulation-rate contribution (~0.35 rad/s for a 4 s lock-to-lock) = 0.7; 1.0 leaves margin
    obs_yaw_rate_bound_radps: float = 1.0
    # added to the largest rim semi-axis of all scenario sets to give r_max (half a drum diameter, so a
    # drum that has just left the rim still maps inside [-1, 1])
    obs_r_margin_m: float = 0.8

    # ---------------------------------------------------------------------------------------------------
    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("float", float):
                if isinstance(value, bool) or not isinstance(value, numbers.Real):
                    raise ValueError(f"EnvConfig.{f.name} must be a number, got {value!r}")
                object.__setattr__(self, f.name, float(value))
            elif f.type in ("int", int):
                if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                    raise ValueError(f"EnvConfig.{f.name} must be an integer, got {value!r}")
                object.__setattr__(self, f.name, int(value))
        for name, choices in (
            ("success_mode", SUCCESS_MODES),
            ("observation", OBSERVATION_MODES),
            ("filter_form", FILTER_FORMS),
        ):
            value = getattr(self, name)
            if value not in choices:
                raise ValueError(f"EnvConfig.{name} must be one of {', '.join(choices)}; got {value!r}")
        for name, lo, hi, lo_closed, hi_closed in _RANGES:
            _check_range(name, getattr(self, name), lo, hi, lo_closed, hi_closed)
        if not self.t_win <= self.t_max:
            raise ValueError(f"EnvConfig.t_win must be in [1, t_max = {self.t_max}], got {self.t_win}")
        if not self.v_min_eff_mps < self.v_max_base_mps:
            raise ValueError(
                f"EnvConfig.v_min_eff_mps must be < v_max_base_mps = {self.v_max_base_mps} "
                f"(the speed band of Eq. 13 would be empty), got {self.v_min_eff_mps}"
            )
        if not self.mu_min < self.mu_max:
            raise ValueError(f"EnvConfig.mu_min must be < mu_max = {self.mu_max}, got {self.mu_min}")
        if not self.mu_min - self.a_perlin > 0.0:
            raise ValueError(
                f"EnvConfig.mu_min must exceed a_perlin = {self.a_perlin} so that adhesion stays "
                f"positive, got {self.mu_min}"
            )
        if not abs(self.alpha_d + self.beta_d - 1.0) <= 1e-9:
            raise ValueError(
                "EnvConfig.alpha_d + beta_d must equal 1 (Eq. 15), "
                f"got {self.alpha_d} + {self.beta_d} = {self.alpha_d + self.beta_d}"
            )

    # ---------------------------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d) -> EnvConfig:
        """Build from a mapping of field names; unknown keys raise ``ValueError`` listing the valid ones."""
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(valid))
        if unknown:
            raise ValueError(
                f"unknown EnvConfig key(s) {', '.join(map(repr, unknown))}; valid keys: {', '.join(valid)}"
            )
        return cls(**dict(d))

    def to_dict(self) -> dict:
        return asdict(self)

    # ---- derived quantities -----------------------------------------------------------------------------
    @property
    def v_max_mps(self) -> float:
        """V_max = max(V_max,f, V_max,b), the speed normaliser of Eq. (18)."""
        return max(self.v_max_forward_mps, self.v_max_reverse_mps)

    @property
    def episode_seconds(self) -> float:
        return self.t_max * self.dt

    @property
    def rollover_limit_rad(self) -> float:
        return math.radians(self.rollover_limit_deg)


# (field, lo, hi, lo_closed, hi_closed); every bound is the physical or mathematical limit of the term.
_RANGES = (
    ("dt", 0.0, 10.0, False, True),
    ("t_max", 1, math.inf, True, False),
    ("sw_max_deg", 0.0, 3600.0, False, True),  # ten steering-wheel turns at most
    ("v_max_forward_mps", 0.0, 10.0, False, True),  # a roller never exceeds 36 km/h
    ("v_max_reverse_mps", 0.0, 10.0, False, True),
    ("t_f", 0.0, math.inf, True, False),
    ("k_p", 0.0, math.inf, True, False),  # weights >= 0: 0 switches a term off for reward ablations
    ("k_v", 0.0, math.inf, True, False),
    ("v_min_eff_mps", 0.0, math.inf, True, False),
    ("v_max_base_mps", 0.0, math.inf, False, False),
    ("k_t", 0.0, 1.0, False, False),  # Eq. (14): k_t in (0, 1)
    ("alpha_d", 0.0, 1.0, True, True),
    ("beta_d", 0.0, 1.0, True, True),
    ("rho_d", 0.0, 1.0, True, False),
    ("k_a", 0.0, math.inf, True, False),
    ("k_t_eff", 0.0, math.inf, True, False),
    ("k_mu", 0.0, math.inf, True, False),
    ("a_perlin", 0.0, 1.0, False, True),
    ("rho_mu", 0.0, 1.0, True, False),
    ("t_win", 1, math.inf, True, False),
    ("eta_mu", 0.0, 1.0, False, False),  # Eq. (23): eta_mu in (0, 1)
    ("delta_mu", 0.0, math.inf, True, False),
    ("eps_h_m", 0.0, math.inf, True, False),
    ("k_term", 0.0, math.inf, True, False),
    ("mu_min", 0.0, 1.5, False, False),
    ("mu_max", 0.0, 1.5, False, False),
    ("heading_noise_rad", 0.0, math.pi, True, True),
    ("rollover_limit_deg", 0.0, 90.0, False, False),
    ("obs_speed_margin", 1.0, math.inf, True, False),
    ("obs_yaw_rate_bound_radps", 0.0, math.inf, False, False),
    ("obs_r_margin_m", 0.0, math.inf, True, False),
)


def _check_range(name, value, lo, hi, lo_closed, hi_closed):
    ok_lo = value >= lo if lo_closed else value > lo
    ok_hi = value <= hi if hi_closed else value < hi
    if not (ok_lo and ok_hi):  # NaN fails both comparisons
        interval = f"{'[' if lo_closed else '('}{lo}, {hi}{']' if hi_closed else ')'}"
        raise ValueError(f"EnvConfig.{name} must be in {interval}, got {value!r}")
