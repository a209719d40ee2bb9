import dataclasses
import math

import pytest

from mudpit.env.config import EnvConfig


def test_defaults_are_the_documented_values():
    cfg = EnvConfig()
    assert (cfg.dt, cfg.t_max, cfg.sw_max_deg) == (0.1, 256, 1500.0)
    assert cfg.episode_seconds == pytest.approx(25.6)
    assert cfg.rho_d == 0.9 and cfg.a_perlin == 0.03
    assert (cfg.mu_min, cfg.mu_max) == (0.35, 0.70)
    assert cfg.alpha_d + cfg.beta_d == pytest.approx(1.0)
    assert 0.0 < cfg.k_t < 1.0 and 0.0 < cfg.eta_mu < 1.0
    assert (cfg.success_mode, cfg.observation, cfg.filter_form) == ("rim", "paper", "textbook")
    assert (cfg.timeout, cfg.failure_charge) == ("terminate", "forfeit")
    assert cfg.v_max_mps == pytest.approx(1.667)  # max(V_max,f = 1.667, V_max,b = 1.0)
    assert cfg.rollover_limit_rad == pytest.approx(math.radians(30.0))
    assert cfg.heading_noise_rad == 0.0


def test_ints_and_floats_are_coerced_and_type_checked():
    cfg = EnvConfig(k_p=50, dt=1)
    assert isinstance(cfg.k_p, float) and cfg.k_p == 50.0
    with pytest.raises(ValueError, match=r"EnvConfig\.t_max must be an integer"):
        EnvConfig(t_max=25.6)
    with pytest.raises(ValueError, match=r"EnvConfig\.t_win must be an integer"):
        EnvConfig(t_win=True)
    with pytest.raises(ValueError, match=r"EnvConfig\.k_v must be a number"):
        EnvConfig(k_v="2")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("k_t", 1.0, r"EnvConfig\.k_t must be in \(0\.0, 1\.0\)"),
        ("k_t", 0.0, r"EnvConfig\.k_t must be in \(0\.0, 1\.0\)"),
        ("eta_mu", 1.0, r"EnvConfig\.eta_mu must be in \(0\.0, 1\.0\)"),
        ("rho_d", 1.0, r"EnvConfig\.rho_d must be in \[0\.0, 1\.0\)"),
        ("dt", 0.0, r"EnvConfig\.dt must be in \(0\.0, 10\.0\]"),
        ("k_p", -1.0, r"EnvConfig\.k_p must be in \[0\.0, inf\)"),
        ("k_p", float("nan"), r"EnvConfig\.k_p must be in \[0\.0, inf\)"),
        ("rollover_limit_deg", 95.0, r"EnvConfig\.rollover_limit_deg must be in \(0\.0, 90\.0\)"),
        ("t_max", 0, r"EnvConfig\.t_max must be in \[1, inf\)"),
        ("history_frames", 0, r"EnvConfig\.history_frames must be in \[1, 64\]"),
        ("history_stride", 0, r"EnvConfig\.history_stride must be in \[1, inf\)"),
        ("shaping_gamma", 1.5, r"EnvConfig\.shaping_gamma must be in \(0\.0, 1\.0\]"),
    ],
)
def test_out_of_range_values_name_field_and_range(field, value, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig(**{field: value})


@pytest.mark.parametrize(
    ("field", "choices"),
    [
        ("success_mode", "rim, whole_machine"),
        ("observation", "paper, extended"),
        ("filter_form", "textbook, printed"),
        ("timeout", "terminate, truncate"),
        ("failure_charge", "forfeit, eq26"),
        ("reward", "ticr, task-climb, ticr-climb"),
        ("speed_band", "velocity, speed"),
    ],
)
def test_unknown_choice_names_field_and_choices(field, choices):
    with pytest.raises(ValueError, match=rf"EnvConfig\.{field} must be one of {choices}; got 'bogus'"):
        EnvConfig(**{field: "bogus"})


def test_cross_field_constraints():
    with pytest.raises(ValueError, match=r"alpha_d \+ beta_d must equal 1.*0\.7 \+ 0\.5"):
        EnvConfig(alpha_d=0.7, beta_d=0.5)
    EnvConfig(alpha_d=0.7, beta_d=0.3)  # fine
    with pytest.raises(ValueError, match=r"EnvConfig\.t_win must be in \[1, t_max = 16\], got 20"):
        EnvConfig(t_max=16, t_win=20)
    with pytest.raises(ValueError, match=r"v_min_eff_mps must be < v_max_base_mps = 1\.5"):
        EnvConfig(v_min_eff_mps=1.5)
    with pytest.raises(ValueError, match=r"mu_min must be < mu_max = 0\.7"):
        EnvConfig(mu_min=0.8)


def test_replace_is_validated_too():
    with pytest.raises(ValueError, match="k_t"):
        dataclasses.replace(EnvConfig(), k_t=1.5)


def test_from_dict_round_trip_and_unknown_keys():
    cfg = EnvConfig.from_dict({"k_p": 80.0, "success_mode": "whole_machine"})
    assert cfg.k_p == 80.0 and cfg.success_mode == "whole_machine"
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError) as err:
        EnvConfig.from_dict({"k_p": 1.0, "kp": 2.0, "gamma": 0.99})
    msg = str(err.value)
    assert "unknown EnvConfig key(s) 'gamma', 'kp'" in msg
    assert "valid keys: dt, t_max, sw_max_deg" in msg and "k_term" in msg and "observation" in msg


def test_config_is_hashable_for_static_jit_arguments():
    assert hash(EnvConfig()) == hash(EnvConfig())
    assert EnvConfig(k_p=1.0) != EnvConfig()
