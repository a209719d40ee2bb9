"""Every coefficient of the MDP (Section 3.1) in one frozen, validated config.

The paper names the coefficients of its action mapping (Eqs. 8-11) and of the TICR reward (Eqs. 12-27)
but prints almost none of their values (only rho_D = 0.9, A_perlin = 0.03, M_best(0) = 1.0 and
T_max = 256). Every other default below is ours, with its unit and its reason next to it.

Reward balance and scale. Eq. (27) adds terms of different units; the paper normalises them "with
respect to their physical units and magnitudes ... so that no single penalty dominates" but prints no
weights. We balance the terms in a base unit of one reward per control step: each dense term is about
1 per step at the edge of what it is there to discourage, and the sparse terms are worth a few seconds
(TAE) or about one escape (terminal) of dense reward. Every coefficient below is then multiplied by one
factor, :data:`REWARD_SCALE` = 4.5, which puts the returns on the scale of the paper's Table 6 (the
derivation is in docs/design.md, "The reward's scale"); the balance is unchanged by it. The figures in
this docstring are in the base unit (the defaults divided by 4.5):

* progress, Eq. (12): k_p = 1 / (v_max_base dt) = 6.67 per metre, so a drum climbing radially at the
  top of the easy-terrain speed band (1.5 m/s) earns +1 per step. Its episode sum telescopes to
  k_p (r_final - r_0): about 22 for an escape of the typical pits (b_m = 3.3 m), at most 37 for the
  largest rims, however the machine drove;
* speed band, Eq. (13): k_v = 1 per m/s. Standing still costs k_v v_min_eff = 0.2 per step;
  overspeeding by 1 m/s costs 1 per step, more than the 0.67 of extra progress the speed brings, so the
  band binds step by step;
* smoothness, Eq. (18): k_a = 4. A full steering reversal passes 0.25 * 2 = 0.5 of the normalised range
  through the filter in one step and costs 4 * 0.5^2 = 1; a uniformly random policy pays about 0.2 per
  step, a smooth one nearly 0;
* time, Eq. (19): k_t,eff = 0.1 per step, 25.6 over a full episode: about the progress of an escape,
  "moderate" beside the terminal reward;
* exploration, Eqs. (21)-(25): k_mu = 40, with a record that decays 0.8 per 0.5-s window. A record
  broken by 0.05-0.2 of A_perlin pays 2-9, the progress of 2-9 steps, once or twice per escape of the
  typical pits (it never fired there with the earlier 0.9 per 1-s window);
* terminal, Eq. (26): k_term = 50, about twice the progress of an escape and the cost of 170 steps
  stalled (0.3 per step), so finishing decides the return without drowning the dense terms.

Measured (``python benchmarks/reward_terms.py``, which prints every term; the README has the table): the
recovery heuristic's escapes of the easy and medium pits sum to progress +22.5, speed -1 to -2,
smoothness -0.2, time -4, exploration +2.6 to +3.8, terminal +50 (return 69-71); its timeout in the
hard pit to -104; the random policy's timeouts to -134 to -149, with smoothness -40 and speed -35 to
-41 the terms that set it apart. Undiscounted, a straight climb at half throttle now beats one at full
throttle (73.7 against 66.7 on the easy pit; the speed band charges the overspeed), while the discount
still rewards the earlier finish (49.9 against 46.1 at gamma 0.99).

Outcome order. With these weights the undiscounted and the discounted (gamma = 0.99) returns order
success > timeout > early failure (tests/env/test_returns.py builds the three cases). Eq. (26)
charges a timeout and a failure the same -k_term, but a rollover at step t also escapes the dense
costs of the T_max - t steps it cuts short, so on its own Eq. (26) makes rolling over cheaper than
waiting out the clock. An early failure (rollover, non-finite state, invalid action) therefore also
forfeits those steps at the worst steady rate a commanded motion pays, the time cost plus the speed
band's penalty for full reverse, k_t,eff + k_v (v_min_eff + V_max,b) = 1.3 per step (``failure_charge
= "forfeit"``, the default; ``"eq26"`` keeps the printed -k_term alone).

Timeout. The paper issues its terminal signal "at termination (success, timeout, or failure)": by
default (``timeout = "terminate"``) reaching T_max ends the episode as terminated, pays -k_term and has
discount 0, for every client (gymnax's ``done`` and ``discount``, Gymnasium's ``terminated``, SB3,
rejax). ``timeout = "truncate"`` is the time-limit-free alternative: no terminal reward at T_max, the
episode is truncated (Gymnasium ``truncated``, gymnax ``info["truncated"]``, ``info["discount"]`` 1),
and a learner that reads the discount bootstraps the value there. gymnax's ``done`` is True at T_max
in both modes, so rejax 0.1.3 and PureJaxRL, which compute their targets with ``1 - done``, treat a
truncated time limit as terminal (without the penalty).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields

from mudpit.options import START_POSES
from mudpit.vehicle.presets import DEFAULT_PRESET, PRESET_START_POSE

#: The factor on every TICR coefficient (k_p, k_v, k_a, k_t,eff, k_mu, k_term; the early-failure forfeit
#: follows from k_t,eff and k_v): the paper's Table 6 puts a success about 680-910 above a failure on
#: its return's scale (the slope of A.C.R. over S.R. across its four algorithms, per test set), where
#: the base-unit balance puts the recovery heuristic's escapes 171-185 above its failures; 4.5 is the
#: mean of the two ratios (3.96 and 4.92), rounded (docs/design.md, "The reward's scale").
REWARD_SCALE = 4.5

SUCCESS_MODES = ("rim", "whole_machine")
OBSERVATION_MODES = ("paper", "extended")
#: The reward a learner sees (see the field ``reward``).
REWARD_MODES = ("ticr", "task-climb", "ticr-climb")
#: What Eq. (13)'s speed band bounds (see the field ``speed_band``).
SPEED_BANDS = ("velocity", "speed")
#: How Eq. (11) is read; see :func:`mudpit.env.actions.filter_command`.
FILTER_FORMS = ("textbook", "printed")
#: What reaching T_max means (see the module docstring).
TIMEOUT_MODES = ("terminate", "truncate")
#: What an early failure is charged (see the module docstring).
FAILURE_CHARGES = ("forfeit", "eq26")


@dataclass(frozen=True)
class EnvConfig:
    """MDP coefficients. Angles in degrees where the name says ``_deg``, SI units otherwise.

    Construct with keywords, ``dataclasses.replace`` or :meth:`from_dict`; every construction is
    validated (``ValueError`` naming the field and its valid range or choices).
    """

    # ---- time ------------------------------------------------------------------------------------------
    dt: float = 0.1  # s, control step; the physics sub-steps run inside it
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
    # "textbook": filtered_t = (1 - k_A) filtered_{t-1} + k_A raw_t, the first-order lag of time constant
    # T_f (0.25 on the new command); "printed": Eq. (11) exactly as printed, with the weights swapped
    # (0.75 on the new command, which hardly smooths). See actions.filter_command.
    filter_form: str = "textbook"

    # ---- TICR dense terms, Eqs. (12)-(20) ---------------------------------------------------------------
    # per metre of radial progress: 1 / (v_max_base dt), +1 per step at 1.5 m/s (module docstring)
    k_p: float = 6.67 * REWARD_SCALE
    # per m/s outside the speed band: standing still costs 0.2 per step, 1 m/s of overspeed 1 per step,
    # more than the 0.67 per step of progress that the extra speed earns
    k_v: float = 1.0 * REWARD_SCALE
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
    # k_a: per unit squared normalised change of the filtered commands; a full steering reversal moves
    # the filtered command by 0.5 of its range in one step and costs 1, a uniformly random policy ~0.2
    # per step, a smooth policy nearly 0
    k_a: float = 4.0 * REWARD_SCALE
    # k_t,eff: 0.1 per step, 25.6 over a whole 256-step episode: "moderate" (Eq. 19), as much as the
    # progress of one escape, half the terminal reward
    k_t_eff: float = 0.1 * REWARD_SCALE

    # ---- terrain-attribute exploration, Eqs. (21)-(25) --------------------------------------------------
    # k_mu: 40 per unit of relative adhesion above the record; the record breaks of the reference
    # controllers on the typical pits (0.05-0.1 above the bar) pay 2-4, the progress of 2-4 steps at speed
    k_mu: float = 40.0 * REWARD_SCALE
    a_perlin: float = 0.03  # A_perlin, Eq. (21): the paper's value (and the terrain layer's bound)
    # rho_mu: EMA weight on the previous smoothed adhesion, mu~_t = rho mu~_{t-1} + (1 - rho) mu_eff_t.
    # 0.7 is a 0.33 s time constant: it removes step-to-step contact jitter but follows a patch change
    # within a few steps (at 1 m/s the drum crosses a 0.1 m terrain cell per step)
    rho_mu: float = 0.7
    # T_win: 5 steps = 0.5 s, 51 windows per episode. At climbing speed (~1 m/s) the drum crosses half a
    # metre per window, a fifth of the noise's 2.5 m wavelength (0.4 /m), so a window sees one patch
    t_win: int = 5
    # eta_mu: 0.8 per window. With M_best(0) = 1 the bar eta^k + delta_mu is 0.56 after 1.5 s and 0.26
    # after 3.5 s: low enough for the field's usual maxima (0.2-0.6) to break it within the 3-4 s
    # escapes of the uncalibrated simulator, and still a bar that only a better patch than the last
    # record clears. With 0.9 per 1 s window (the "slow decay" the paper asks for, at its 15-23 s
    # escapes) the reference controllers' escapes here never fired it (benchmarks/reward_terms.py).
    eta_mu: float = 0.8
    # delta_mu: 0.05 in units of A_perlin (0.0015 in adhesion), above contact-patch jitter, far below
    # the field's +-1 range
    delta_mu: float = 0.05
    # eps_h: 1 cm of climb per 0.5-s window (2 cm/s); more than the sinkage jitter of a stationary
    # drum, less than any real climb (0.1 m/s up a 20 % slope gives 2 cm/s)
    eps_h_m: float = 0.01

    # ---- terminal, Eq. (26) -----------------------------------------------------------------------------
    # +k_term on success, -k_term on failure or (timeout = "terminate") timeout; see the module docstring
    k_term: float = 50.0 * REWARD_SCALE
    # "terminate": T_max ends the episode as a failure (-k_term, discount 0), the paper's reading;
    # "truncate": a penalty-free, bootstrapped time limit
    timeout: str = "terminate"
    # "forfeit": an early failure also pays forfeit_rate for each step it cuts short; "eq26": -k_term only
    failure_charge: str = "forfeit"

    # ---- normalisation extrema --------------------------------------------------------------------------
    mu_min: float = 0.35  # global extrema of the nominal adhesion in the training set (S_mu), Eq. (16)
    mu_max: float = 0.70

    # ---- episode set-up and termination -----------------------------------------------------------------
    heading_noise_rad: float = 0.0  # std of the initial heading noise; 0 for test sets (deterministic)
    # The paper never says where in the pit the machine starts. "drum-over-centre": the drum centre over
    # the pit-bottom centre (the rear wheels then stand on the back wall); "cg-over-centre": the whole
    # machine's centre of mass over it (drum 1.10 m further up the front wall, but never closer than one
    # drum radius to the rim: env/params.start_drum_lead_m). The default is the pose the default vehicle
    # preset was fitted with.
    start_pose: str = PRESET_START_POSE[DEFAULT_PRESET]
    # Roll or pitch of either frame beyond 30 deg ends the episode as a failure. The static tip-over
    # angle from Tables 1/3 is about atan(0.99 m half-track / 0.85 m CG height) = 49 deg; 30 deg keeps a
    # margin for dynamics, and it is far above what the pits ask (the 3.18 m wheelbase bridges the
    # bowl; the steepest grid pit, d 0.96 / b_m 1.0, pitches the frame by about 17 deg).
    rollover_limit_deg: float = 30.0
    success_mode: str = "rim"  # "rim": drum ground point leaves the rim ellipse; "whole_machine": all out
    observation: str = "paper"  # "paper": the 9-D Eq. (7); "extended": adds heading, tilt and slips
    # Memory the paper's state lacks (docs/beyond.md): the observation is the last ``history_frames``
    # observations, newest first, ``history_stride`` control steps apart (4 x 5 spans 1.5 s); 1 is
    # Eq. (7)'s memoryless state. A reset fills the history with its own observation, so nothing of an
    # earlier episode is ever seen.
    history_frames: int = 1
    history_stride: int = 1

    # ---- the reward a learner sees (docs/beyond.md) -----------------------------------------------------
    # "ticr": Eq. (27). "task-climb": the task alone (Eq. 26's terminal reward, with the failure charge
    # above) plus potential-based shaping on the climb height (Ng, Harada and Russell 1999),
    # F = gamma_s Phi(s') - Phi(s), Phi = k_climb * climb height, Phi = 0 at a terminal state: over any
    # episode the discounted shaping sums to -Phi(s_0) whatever the machine did, so it changes no
    # policy's ranking, and unlike Eq. (12) it never charges backing off the wall to retry.
    # "ticr-climb": Eq. (27) plus the same shaping, which by the same argument leaves the TICR's optimal
    # policy unchanged and adds a step-by-step signal of height to its radial progress.
    reward: str = "ticr"
    # k_climb per metre of climb: a climb of a 1-m pit (the deepest training pits are 0.96 m) is worth
    # one escape's terminal reward, so the shaping is heard beside k_term
    k_climb: float = 50.0 * REWARD_SCALE
    # gamma_s must be the learner's discount for the invariance to hold; a training checks that it is
    shaping_gamma: float = 0.99
    # Eq. (13)'s band on the signed velocity ("velocity", as printed) charges reversing as a shortfall
    # of v_min_eff, so a back-off to gain a run-up costs k_v (v_min_eff + |v|) per step; "speed" puts
    # the band on |v|: a reversal inside the band costs nothing, a stall or a spin in place still does
    speed_band: str = "velocity"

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
            ("reward", REWARD_MODES),
            ("speed_band", SPEED_BANDS),
            ("filter_form", FILTER_FORMS),
            ("timeout", TIMEOUT_MODES),
            ("failure_charge", FAILURE_CHARGES),
            ("start_pose", START_POSES),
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
    def forfeit_rate(self) -> float:
        """Reward per forfeited step charged to an early failure (0 with ``failure_charge="eq26"``).

        The time cost plus the speed band's penalty for driving in full reverse, the most a steady
        commanded motion pays per step, so that no early failure pays less than living out the clock.
        """
        if self.failure_charge == "eq26":
            return 0.0
        return self.k_t_eff + self.k_v * (self.v_min_eff_mps + self.v_max_reverse_mps)

    @property
    def history_length(self) -> int:
        """Observations the history keeps to stack ``history_frames`` of them ``history_stride`` apart."""
        return (self.history_frames - 1) * self.history_stride + 1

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
    ("history_frames", 1, 64, True, True),  # 64 frames of 9-15 entries: a network input, not a log
    ("history_stride", 1, math.inf, True, False),
    ("k_climb", 0.0, math.inf, True, False),
    ("shaping_gamma", 0.0, 1.0, False, True),
)


def _check_range(name, value, lo, hi, lo_closed, hi_closed):
    ok_lo = value >= lo if lo_closed else value > lo
    ok_hi = value <= hi if hi_closed else value < hi
    if not (ok_lo and ok_hi):  # NaN fails both comparisons
        interval = f"{'[' if lo_closed else '('}{lo}, {hi}{']' if hi_closed else ')'}"
        raise ValueError(f"EnvConfig.{name} must be in {interval}, got {value!r}")
