"""Action mapping and command shaping, Eqs. (8)-(11) (Section 3.1.2).

The policy emits a = (a_sw, a_vel) in [-1, 1]^2 (Eqs. 8-9). It is mapped to a steering-wheel angle and a
longitudinal speed (Eq. 10) and then low-pass filtered (Eq. 11) into the reference commands that the
vehicle's low-level loops track. All functions are pure JAX and broadcast over leading batch axes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mudpit.env.config import EnvConfig


def action_is_valid(a: jax.Array) -> jax.Array:
    """True where an action is usable: trailing axis of size 2 and both entries finite.

    Returns a bool array of shape ``a.shape[:-1]``. The shape test is static; a wrong shape gives an
    all-False array of the leading shape rather than an exception, so a jitted step never raises.
    """
    a = jnp.asarray(a)
    if a.ndim == 0 or a.shape[-1] != 2:
        return jnp.zeros(a.shape[:-1] if a.ndim else (), dtype=bool)
    return jnp.all(jnp.isfinite(a), axis=-1)


def sanitize_action(a: jax.Array) -> jax.Array:
    """Clip to [-1, 1] and replace non-finite entries by 0.

    The clip is the documented standard, not a silent fix: Gaussian policies (PPO, TAMPO's actor before
    its tanh head, exploration noise in DDPG) sample outside the box, and Eq. (9) defines the commands
    only on [-1, 1]. Non-finite entries become 0 (straight steering, zero speed: the safe command) so
    that the simulator never sees NaN; the environment reports them through :func:`action_is_valid`.
    """
    a = jnp.asarray(a)
    return jnp.clip(jnp.where(jnp.isfinite(a), a, 0.0), -1.0, 1.0)


def map_action(a: jax.Array, cfg: EnvConfig) -> tuple[jax.Array, jax.Array]:
    """Eq. (10): normalised action (..., 2) -> (theta_sw in deg, v_x in m/s).

    theta_sw = SW_max a_sw; v_x = V_max,f a_vel for a_vel >= 0 and V_max,b a_vel for a_vel < 0, so
    forward commands fill [0, V_max,f] and reverse commands [-V_max,b, 0). The action is passed through
    :func:`sanitize_action` first.
    """
    a = sanitize_action(a)
    a_sw, a_vel = a[..., 0], a[..., 1]
    theta_sw_deg = cfg.sw_max_deg * a_sw
    v_x_mps = jnp.where(a_vel >= 0.0, cfg.v_max_forward_mps * a_vel, cfg.v_max_reverse_mps * a_vel)
    return theta_sw_deg, v_x_mps


def smoothing_factor(cfg: EnvConfig) -> float:
    """k_A = dt / (T_f + dt), in (0, 1] (Eq. 11's smoothing factor; 1 when T_f = 0)."""
    return cfg.dt / (cfg.t_f + cfg.dt)


def previous_weight(cfg: EnvConfig) -> float:
    """Weight that :func:`filter_command` puts on the previous filtered command.

    ``"textbook"`` (default): 1 - k_A = T_f / (T_f + dt), 0.75 with the defaults, the first-order lag of
    time constant T_f. ``"printed"``: k_A itself, 0.25 (75 % of each new command passes at once).
    """
    k_a = smoothing_factor(cfg)
    return 1.0 - k_a if cfg.filter_form == "textbook" else k_a


def filter_command(prev_filtered, raw, cfg: EnvConfig):
    """Eq. (11): first-order low-pass filter of the commands, applied leaf-wise to any pytree of arrays.

    With k_A = dt / (T_f + dt) (Eq. 11's definition) the textbook discretisation of a lag with time
    constant T_f is filtered_t = (1 - k_A) filtered_{t-1} + k_A raw_t: with dt 0.1 s and T_f 0.3 s it
    passes 0.25 of a new command per step and reaches 1 - 1/e of a step after about T_f. That is what
    the paper asks of the filter ("to improve smoothness and training stability") and it is the default
    (``cfg.filter_form = "textbook"``). Eq. (11) as printed swaps the weights, filtered_t =
    k_A filtered_{t-1} + (1 - k_A) raw_t: 0.75 on the new command, an effective time constant of
    -dt / ln(0.25) = 0.07 s at a 0.1 s step, which hardly smooths at all, and smooths *more* the shorter
    T_f is. ``"printed"`` keeps that literal reading as an option. The weight in use is
    :func:`previous_weight`.
    """
    w = previous_weight(cfg)
    return jax.tree_util.tree_map(lambda p, r: w * p + (1.0 - w) * r, prev_filtered, raw)
