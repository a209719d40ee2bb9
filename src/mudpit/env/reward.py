"""Terrain-Interaction Critical Reward (TICR), Eqs. (12)-(27) (Section 3.1.3).

R_total = R_self + R_TAE + R_terminal (Eq. 27), with the dense ego-behaviour reward
R_self = r_progress + r_speed + r_smooth + r_time (Eq. 20), the sparse terrain-attribute exploration
reward R_TAE (Eqs. 21-25) and the terminal reward (Eq. 26, plus the forfeit of an early failure; the
weights and that addition are explained in :mod:`mudpit.env.config`).

Each equation is a small pure function below; :func:`reward_step` composes them and carries every piece
of per-episode memory in a :class:`RewardState` pytree of fixed-size arrays, so one step jits, vmaps over
environments and scans over time. Beside it, the task reward with potential-based shaping on the
climb height (:func:`potential_shaping`), which ``EnvConfig.reward = "task-climb"`` gives a learner
instead and ``"ticr-climb"`` adds to the TICR (docs/beyond.md). The penalty terms carry their sign
explicitly (the text extraction of the paper drops minus signs; Eqs. 13, 18 and 19 are described as
penalties, so they are <= 0 here).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mudpit.env.config import EnvConfig

#: M_best at the start of every episode, as the paper states (Section 3.1.3 (2)).
M_BEST_INIT = 1.0


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class RewardSignals:
    """What the environment measures each control step for the reward (all scalars or same-shape arrays).

    Units: m, m/s, deg; ``g_c`` and ``g_max`` are dimensionless slope magnitudes |grad z|.
    """

    r_s: jax.Array  # horizontal distance drum CG -> pit-bottom centre (m)
    mu_eff: jax.Array  # effective adhesion over the drum's contact patch
    mu_base: jax.Array  # the scenario's nominal adhesion mu_base,i
    g_c: jax.Array  # local slope magnitude under the drum
    g_max: jax.Array  # the scenario's largest slope, 2 d / b_m (short axis, at the rim; Eq. 2)
    v_forward_mps: jax.Array  # drum longitudinal speed, positive forward (v_veh of Eq. 13)
    climb_height_m: jax.Array  # drum elevation above the pit bottom, d - h_sink
    theta_sw_filtered_deg: jax.Array  # filtered steering command of Eq. (11)
    v_filtered_mps: jax.Array  # filtered speed command of Eq. (11)
    success: jax.Array  # bool: the episode ends in success this step
    failure: jax.Array  # bool: the episode ends early this step (rollover, non-finite state, bad action)
    timeout: jax.Array  # bool: T_max reached this step and it counts as a terminal timeout (Eq. 26)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class RewardState:
    """Per-episode reward memory (leading batch axes allowed on every leaf)."""

    r_s_prev: jax.Array  # r_s at the previous step (Eq. 12)
    d_star: jax.Array  # D*_{t-1} (Eq. 17)
    mu_ema: jax.Array  # mu~_{t-1}, EMA of mu_eff (Eq. 21)
    mu_rel_buf: jax.Array  # (T_win,) ring of mu_rel; slot t % T_win holds step t; -inf = not yet seen
    climb_buf: jax.Array  # (T_win,) ring of climb heights; slot t % T_win holds step t (slot 0: reset)
    step: jax.Array  # int32, control steps taken in this episode (0 after reset)
    m_best: jax.Array  # M_best (Eqs. 23-25)
    theta_prev_deg: jax.Array  # previous filtered steering command (Eq. 18)
    v_prev_mps: jax.Array  # previous filtered speed command (Eq. 18)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class RewardTerms:
    """Every term of one step, reported separately."""

    progress: jax.Array  # r_progress, Eq. (12)
    speed: jax.Array  # r_speed, Eq. (13), <= 0
    smooth: jax.Array  # r_smooth, Eq. (18), <= 0
    time: jax.Array  # r_time, Eq. (19), = -k_t,eff
    self_: jax.Array  # R_self, Eq. (20)
    tae: jax.Array  # R_TAE, Eq. (25), >= 0
    terminal: jax.Array  # R_terminal: Eq. (26) plus the forfeit below
    forfeit: jax.Array  # the early-failure forfeit inside ``terminal`` (<= 0; 0 on every other step)
    total: jax.Array  # R_total, Eq. (27)
    climb_shaping: jax.Array  # gamma_s Phi(s') - Phi(s) on the climb height (computed in both modes)
    reward: jax.Array  # what the learner sees (:func:`learner_reward`)
    difficulty: jax.Array  # D_t, Eq. (15)
    difficulty_smoothed: jax.Array  # D*_t, Eq. (17)
    v_max_adap: jax.Array  # Eq. (14), m/s
    mu_rel: jax.Array  # Eq. (21)
    window_max: jax.Array  # m_mu,t, Eq. (22)
    window_climb: jax.Array  # Delta h over the last T_win steps, climb_t - climb_{t - T_win} (m)
    m_best: jax.Array  # M_best after this step's forgetting / update
    window_end: jax.Array  # bool: t is a multiple of T_win (forgetting and evaluation happened)
    tae_fired: jax.Array  # bool: both R_TAE conditions held
    nonfinite: jax.Array  # bool: a signal was NaN/Inf; dense terms were zeroed and the memory kept


# ---- dense ego-behaviour terms, Eqs. (12)-(20) -----------------------------------------------------------


def progress_reward(r_s, r_s_prev, k_p):
    """Eq. (12): r_progress = k_p (r_s,t - r_s,t-1); negative when the drum moves back toward the centre."""
    return k_p * (r_s - r_s_prev)


def normalized_adhesion(mu_eff, mu_min, mu_max):
    """Eq. (16), first line: (mu_eff - mu_min) / (mu_max - mu_min), clipped to [0, 1].

    mu_min and mu_max are the extrema of the *nominal* adhesion of the training set, but mu_eff carries
    the +-A_perlin perturbation, so it can fall up to A_perlin outside them. The clip keeps D_t in the
    [0, 1] that Eq. (14) and the paper's "D*_t in [0, 1]" assume.
    """
    return jnp.clip((mu_eff - mu_min) / (mu_max - mu_min), 0.0, 1.0)


def normalized_slope(g_c, g_max, g_min=0.0):
    """Eq. (16), second line: (g_c - g_min) / (g_max - g_min) with g_min = 0, clipped to [0, 1].

    g_max is the scenario's maximum slope implied by the pit parameters (Eq. 2 at the rim on the short
    axis: 2 d / b_m). The clip covers the rim fillet and a drum sitting on the rim edge.
    """
    span = jnp.maximum(g_max - g_min, 1e-6)  # a flat "pit" (d = 0) must not divide by zero
    return jnp.clip((g_c - g_min) / span, 0.0, 1.0)


def instantaneous_difficulty(mu_eff, g_c, g_max, cfg: EnvConfig):
    """Eq. (15): D_t = alpha_D (1 - mu_nor) + beta_D g_nor, in [0, 1] since alpha_D + beta_D = 1."""
    mu_nor = normalized_adhesion(mu_eff, cfg.mu_min, cfg.mu_max)
    g_nor = normalized_slope(g_c, g_max)
    return cfg.alpha_d * (1.0 - mu_nor) + cfg.beta_d * g_nor


def smooth_difficulty(d_star_prev, d_t, rho_d):
    """Eq. (17): D*_t = rho_D D*_{t-1} + (1 - rho_D) D_t."""
    return rho_d * d_star_prev + (1.0 - rho_d) * d_t


def adaptive_speed_limit(d_star, cfg: EnvConfig):
    """Eq. (14): v_max_adap = max(v_min_eff, v_max_base (1 - k_t D*_t)) (m/s), never below v_min_eff."""
    return jnp.maximum(cfg.v_min_eff_mps, cfg.v_max_base_mps * (1.0 - cfg.k_t * d_star))


def speed_reward(v_veh, v_max_adap, cfg: EnvConfig):
    """Eq. (13): r_speed = -k_v [max(0, v_min_eff - v_veh) + max(0, v_veh - v_max_adap)].

    Zero inside the band [v_min_eff, v_max_adap]; linear in the shortfall below (the "no-progress"
    penalty, which also covers reversing: v_veh < 0 is a shortfall of v_min_eff - v_veh) and in the
    excess above (overspeed). With ``cfg.speed_band = "speed"`` the band is on |v_veh| instead
    (docs/beyond.md): reversing inside it costs nothing.
    """
    v_veh = jnp.abs(v_veh) if cfg.speed_band == "speed" else v_veh
    too_slow = jnp.maximum(0.0, cfg.v_min_eff_mps - v_veh)
    too_fast = jnp.maximum(0.0, v_veh - v_max_adap)
    return -cfg.k_v * (too_slow + too_fast)


def smoothness_reward(theta_deg, theta_prev_deg, v_mps, v_prev_mps, cfg: EnvConfig):
    """Eq. (18): r_smooth = -k_a || (dtheta~ / SW_max, dv~ / V_max) ||_2^2, V_max = max(V_max,f, V_max,b).

    Squared Euclidean norm of the step change of the normalised *filtered* commands.
    """
    d_sw = (theta_deg - theta_prev_deg) / cfg.sw_max_deg
    d_v = (v_mps - v_prev_mps) / cfg.v_max_mps
    return -cfg.k_a * (d_sw**2 + d_v**2)


def time_reward(cfg: EnvConfig):
    """Eq. (19): r_time = -k_t,eff, a fixed cost per step."""
    return -cfg.k_t_eff


def self_reward(r_progress, r_speed, r_smooth, r_time):
    """Eq. (20): R_self = r_progress + r_speed + r_smooth + r_time."""
    return r_progress + r_speed + r_smooth + r_time


# ---- terrain-attribute exploration, Eqs. (21)-(25) ---------------------------------------------------------


def adhesion_ema(mu_ema_prev, mu_eff, rho_mu):
    """EMA of Eq. (21): mu~_t = rho_mu mu~_{t-1} + (1 - rho_mu) mu_eff,t (rho_mu: weight on the past)."""
    return rho_mu * mu_ema_prev + (1.0 - rho_mu) * mu_eff


def relative_adhesion(mu_ema, mu_base, a_perlin):
    """Eq. (21): mu_rel = (mu~ - mu_base) / A_perlin, clipped to the [-1, 1] the paper states.

    The field's perturbation is bounded by A_perlin, so the clip is inactive for a correct field; it
    guarantees that one bad contact sample cannot produce an unbounded R_TAE.
    """
    return jnp.clip((mu_ema - mu_base) / a_perlin, -1.0, 1.0)


def window_max(mu_rel_buf):
    """Eq. (22): m_mu,t = max over i = max(1, t - T_win + 1) .. t of mu_rel_i.

    ``mu_rel_buf`` is the ring of the last T_win values; slots not yet written in this episode hold -inf
    and therefore never win, which is the max(1, .) of the paper's index range.
    """
    return jnp.max(mu_rel_buf, axis=-1)


def forget_record(m_best, window_end, eta_mu):
    """Eq. (23): M_best <- eta_mu M_best, applied once every T_win steps (when ``window_end``)."""
    return jnp.where(window_end, eta_mu * m_best, m_best)


def record_broken(m_mu, m_best, delta_mu):
    """Eq. (24): m_mu,t > M_best + delta_mu (against the already decayed record)."""
    return m_mu > m_best + delta_mu


def progress_made(delta_h, eps_h):
    """Effective-progress condition: elevation gain over the window Delta h_Twin >= eps_h."""
    return delta_h >= eps_h


def exploration_reward(m_mu, m_best, delta_h, window_end, cfg: EnvConfig):
    """Eqs. (23)-(25) at one step: returns (R_TAE, M_best after this step, fired).

    At the end of each window (t a multiple of T_win) the record is first decayed (Eq. 23), then
    R_TAE = k_mu (m_mu - M_best - delta_mu) is paid and M_best <- m_mu if and only if the record is broken
    (Eq. 24) *and* the drum climbed at least eps_h over the window; otherwise R_TAE = 0. Between window
    ends nothing is evaluated.

    With M_best(0) = 1.0 and mu_rel <= 1, no record can be broken until forgetting has brought M_best
    below 1 - delta_mu, i.e. before window k = ceil(log(1 - delta_mu) / log(eta_mu)). With the defaults
    (0.9, 0.05) that is already the first window end, but only for a window max above 0.9 + 0.05 = 0.95;
    the bar then falls as eta_mu^k + delta_mu while no record is set. So the bonus never pays for the
    first contact with ordinary ground: it pays for beating a slowly falling bar.
    """
    decayed = forget_record(m_best, window_end, cfg.eta_mu)
    fired = window_end & record_broken(m_mu, decayed, cfg.delta_mu) & progress_made(delta_h, cfg.eps_h_m)
    r_tae = jnp.where(fired, cfg.k_mu * (m_mu - decayed - cfg.delta_mu), 0.0)
    return r_tae, jnp.where(fired, m_mu, decayed), fired


# ---- terminal and total, Eqs. (26)-(27) -----------------------------------------------------------------


def terminal_reward(success, failure, timeout, k_term):
    """Eq. (26): +k_term on success, -k_term on timeout or failure, 0 on non-terminal steps.

    ``timeout`` is True only where reaching T_max is a terminal timeout (``EnvConfig.timeout =
    "terminate"``); a truncated time limit pays nothing here. A step flagged both success and failure
    (e.g. a rollover on the rim) counts as a failure: an overturned machine has not escaped.
    """
    success = jnp.asarray(success, dtype=bool)
    bad = jnp.asarray(failure, dtype=bool) | jnp.asarray(timeout, dtype=bool)
    return jnp.where(bad, -k_term, jnp.where(success, k_term, 0.0))


def failure_forfeit(failure, steps_left, forfeit_rate):
    """The charge of an early failure for the ``steps_left`` = T_max - t steps it cuts short (<= 0).

    Without it an episode that ends in a rollover at step t escapes the dense costs of its remaining
    steps and pays less than one that waits for the timeout (see :mod:`mudpit.env.config`).
    """
    return jnp.where(jnp.asarray(failure, dtype=bool), -forfeit_rate * jnp.maximum(steps_left, 0), 0.0)


def total_reward(r_self, r_tae, r_terminal):
    """Eq. (27): R_total = R_self + R_TAE + R_terminal."""
    return r_self + r_tae + r_terminal


# ---- beside the TICR: the task reward with potential-based shaping -------------------------------------


def climb_potential(climb_height_m, k_climb):
    """Phi(s) = k_climb * climb height: the potential of the shaping below (per metre of climb)."""
    return k_climb * climb_height_m


def potential_shaping(phi, phi_next, terminal, gamma):
    """F = gamma Phi(s') - Phi(s) with Phi(s') = 0 when s' is terminal (Ng, Harada and Russell 1999).

    Zero at terminal states is what keeps the invariance in an episodic task: the discounted sum over an
    episode of T steps telescopes to gamma^T Phi(s_T) - Phi(s_0) = -Phi(s_0), the same for every policy
    from that start, so the optimal policy is unchanged. Where ``terminal`` is True ``phi_next`` is not
    read (it may be NaN after a diverged step).
    """
    return jnp.where(terminal, 0.0, gamma * phi_next) - phi


def learner_reward(total, terminal_reward, shaping, cfg: EnvConfig):
    """The reward a step returns: Eq. (27)'s total (``reward="ticr"``); the terminal reward (Eq. 26 with
    the failure charge) plus the climb shaping (``"task-climb"``); or the total plus the shaping
    (``"ticr-climb"``)."""
    return {
        "ticr": total,
        "task-climb": terminal_reward + shaping,
        "ticr-climb": total + shaping,
    }[cfg.reward]


# ---- the stateful step ------------------------------------------------------------------------------------


def reward_init(signals: RewardSignals, cfg: EnvConfig) -> RewardState:
    """Reward memory at reset, from the signals measured in the settled initial state.

    Only the continuous fields of ``signals`` are read (the flags are ignored). D*_0 is set to the
    instantaneous D_0 rather than 0 (the paper does not say), so that the speed band does not start wide
    open on hard terrain; mu~_0 = mu_eff,0; the mu_rel ring starts empty (-inf) and the climb ring full of
    the initial climb height (so the first window's Delta h is measured from the reset). Vmappable.
    """
    dtype = jnp.result_type(float)
    mu_eff = jnp.asarray(signals.mu_eff, dtype)
    batch = mu_eff.shape
    ring = (*batch, cfg.t_win)
    return RewardState(
        r_s_prev=jnp.asarray(signals.r_s, dtype),
        d_star=jnp.asarray(instantaneous_difficulty(mu_eff, signals.g_c, signals.g_max, cfg), dtype),
        mu_ema=mu_eff,
        mu_rel_buf=jnp.full(ring, -jnp.inf, dtype),
        climb_buf=jnp.broadcast_to(jnp.asarray(signals.climb_height_m, dtype)[..., None], ring),
        step=jnp.zeros(batch, jnp.int32),
        m_best=jnp.full(batch, M_BEST_INIT, dtype),
        theta_prev_deg=jnp.asarray(signals.theta_sw_filtered_deg, dtype),
        v_prev_mps=jnp.asarray(signals.v_filtered_mps, dtype),
    )


_CONTINUOUS = (
    "r_s",
    "mu_eff",
    "mu_base",
    "g_c",
    "g_max",
    "v_forward_mps",
    "climb_height_m",
    "theta_sw_filtered_deg",
    "v_filtered_mps",
)


def reward_step(rstate: RewardState, s: RewardSignals, cfg: EnvConfig) -> tuple[RewardState, RewardTerms]:
    """One control step of the TICR: the new memory and every term (Eqs. 12-27).

    Written for one environment (scalar signals, ``(T_win,)`` rings); ``jax.vmap`` it over a batch.
    When any continuous signal is NaN/Inf (a diverged simulator step, which the environment ends as a
    failure), the dense and exploration terms are 0, the terminal term is still paid, and the memory is
    left as it was, so a non-finite value never reaches the learner.
    """
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(getattr(s, n))) for n in _CONTINUOUS]))
    t = rstate.step + 1
    slot = t % cfg.t_win
    window_end = slot == 0

    r_progress = progress_reward(s.r_s, rstate.r_s_prev, cfg.k_p)
    d_t = instantaneous_difficulty(s.mu_eff, s.g_c, s.g_max, cfg)
    d_star = smooth_difficulty(rstate.d_star, d_t, cfg.rho_d)
    v_adap = adaptive_speed_limit(d_star, cfg)
    r_speed = speed_reward(s.v_forward_mps, v_adap, cfg)
    r_smooth = smoothness_reward(
        s.theta_sw_filtered_deg, rstate.theta_prev_deg, s.v_filtered_mps, rstate.v_prev_mps, cfg
    )
    r_time = jnp.full_like(r_progress, time_reward(cfg))
    r_self = self_reward(r_progress, r_speed, r_smooth, r_time)

    mu_ema = adhesion_ema(rstate.mu_ema, s.mu_eff, cfg.rho_mu)
    mu_rel = relative_adhesion(mu_ema, s.mu_base, cfg.a_perlin)
    mu_rel_buf = rstate.mu_rel_buf.at[slot].set(mu_rel)
    m_mu = window_max(mu_rel_buf)
    # Read before write: the slot about to be overwritten holds the climb height of step t - T_win, the
    # start of the window that ends now, so Delta h spans exactly T_win steps.
    delta_h = s.climb_height_m - rstate.climb_buf[slot]
    climb_buf = rstate.climb_buf.at[slot].set(s.climb_height_m)
    r_tae, m_best, fired = exploration_reward(m_mu, rstate.m_best, delta_h, window_end, cfg)

    zero = jnp.zeros_like(r_progress)
    r_progress, r_speed, r_smooth, r_time, r_self, r_tae = (
        jnp.where(finite, x, zero) for x in (r_progress, r_speed, r_smooth, r_time, r_self, r_tae)
    )
    fired = fired & finite
    r_forfeit = failure_forfeit(s.failure, cfg.t_max - t, cfg.forfeit_rate).astype(r_progress.dtype)
    r_term = terminal_reward(s.success, s.failure, s.timeout, cfg.k_term).astype(r_progress.dtype) + r_forfeit
    total = total_reward(r_self, r_tae, r_term)
    ends = jnp.asarray(s.success, bool) | jnp.asarray(s.failure, bool) | jnp.asarray(s.timeout, bool)
    climb_before = rstate.climb_buf[rstate.step % cfg.t_win]  # step t - 1's slot of the ring
    shaping = potential_shaping(
        climb_potential(climb_before, cfg.k_climb),
        climb_potential(s.climb_height_m, cfg.k_climb),
        ends,
        cfg.shaping_gamma,
    ).astype(r_progress.dtype)

    candidate = RewardState(
        r_s_prev=s.r_s,
        d_star=d_star,
        mu_ema=mu_ema,
        mu_rel_buf=mu_rel_buf,
        climb_buf=climb_buf,
        step=t,
        m_best=m_best,
        theta_prev_deg=s.theta_sw_filtered_deg,
        v_prev_mps=s.v_filtered_mps,
    )
    kept = dataclasses.replace(rstate, step=t)  # the step counter advances regardless
    new_state = jax.tree_util.tree_map(
        lambda new, old: jnp.where(finite, new, old).astype(old.dtype), candidate, kept
    )
    terms = RewardTerms(
        progress=r_progress,
        speed=r_speed,
        smooth=r_smooth,
        time=r_time,
        self_=r_self,
        tae=r_tae,
        terminal=r_term,
        forfeit=r_forfeit,
        total=total,
        climb_shaping=shaping,
        reward=learner_reward(total, r_term, shaping, cfg),
        difficulty=d_t,
        difficulty_smoothed=d_star,
        v_max_adap=v_adap,
        mu_rel=mu_rel,
        window_max=m_mu,
        window_climb=delta_h,
        m_best=new_state.m_best,
        window_end=window_end,
        tae_fired=fired,
        nonfinite=~finite,
    )
    return new_state, terms
