import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.vehicle import hydraulics as h
from mudpit.vehicle.params import SteeringParams

SP = SteeringParams()


@pytest.mark.parametrize("delta_deg", [-35.0, -10.0, 0.0, 12.0, 30.0])
def test_cylinder_torque_equals_virtual_work_of_the_line_pressures(delta_deg):
    """tau = p_A dV_A/d(delta) + p_B dV_B/d(delta): the mechanism conserves hydraulic power."""
    d = np.radians(delta_deg)
    p_a, p_b = 7.0e6, 13.0e6
    eps = 1e-5
    with jax.enable_x64(True):  # float64 for the finite difference (docs/design.md §1)

        def volumes(x):
            ll, lr, _, _ = h.cylinder_geometry(SP, jnp.float64(x))
            return np.array(h.line_volumes(SP, ll, lr), dtype=np.float64)

        dv = (volumes(d + eps) - volumes(d - eps)) / (2 * eps)
        tau = float(h.articulation_torque(SP, jnp.float64(d), p_a, p_b))
    assert tau == pytest.approx(p_a * dv[0] + p_b * dv[1], rel=1e-6)


def test_full_lock_fits_the_table2_rod_travel():
    for sign in (-1.0, 1.0):
        ll, lr, _, _ = h.cylinder_geometry(SP, sign * SP.articulation_limit_rad)
        stroke = np.array([float(ll), float(lr)]) - h.stroke_centre_length(SP)
        assert np.all(np.abs(stroke) <= 0.5 * SP.rod_travel_m)


def test_pressurising_line_b_turns_left():
    assert float(h.articulation_torque(SP, 0.0, SP.tank_pressure_pa, SP.supply_pressure_pa)) > 0.0
    assert float(h.articulation_torque(SP, 0.0, SP.supply_pressure_pa, SP.tank_pressure_pa)) < 0.0


def test_pressures_stay_between_tank_and_relief_against_a_blocked_mechanism():
    """Spool wide open against a locked articulation: the line pressure rises to the source, the relief
    valve caps it, and the implicit update never overshoots."""
    spool, p_a, p_b = 0.0, 10e6, 10e6
    for _ in range(300):
        spool, p_a, p_b = h.hydraulics_step(SP, 0.01, 0.0, 0.0, spool, p_a, p_b, delta_ref=0.5)
    assert float(spool) == pytest.approx(1.0, abs=1e-3)
    assert float(p_b) == pytest.approx(SP.supply_pressure_pa, rel=0.02)
    assert float(p_a) == pytest.approx(SP.tank_pressure_pa, rel=0.05)


def test_steering_wheel_maps_linearly_onto_the_articulation_range():
    assert float(h.articulation_reference(SP, 750.0)) == pytest.approx(0.5 * SP.articulation_limit_rad)
    assert float(h.articulation_reference(SP, 5000.0)) == pytest.approx(SP.articulation_limit_rad)
