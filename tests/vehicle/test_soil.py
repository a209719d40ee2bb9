"""The soil as state: the rut map and the laws that read it, each against a hand calculation."""

import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.terrain.pit import InclinedPlane
from mudpit.terrain.scenarios import scenario_set
from mudpit.vehicle import soil
from mudpit.vehicle.contact import bulldozing_resistance, contact_forces, stick_damping, submerged_chord
from mudpit.vehicle.geometry import contact_layout, vehicle_geometry
from mudpit.vehicle.params import VehicleParams

P = VehicleParams()
LAYOUT = contact_layout(P)
E = LAYOUT.wheel.size
DRUM = LAYOUT.wheel == 0
TYRE = ~DRUM
N = P.soil.n
CELL_X = soil.ORIGIN_XY[0] + (np.arange(soil.NX) + 0.5) * soil.CELL_M
CELL_Y = soil.ORIGIN_XY[1] + (np.arange(soil.NY) + 0.5) * soil.CELL_M


def pressed(depth, where=lambda x, y: np.ones_like(x, bool), dug=0.0):
    """A rut map dug to ``dug`` and its column pressed ``depth`` below that (its floor at ``dug + depth``)
    on the cells whose centres satisfy ``where``, virgin elsewhere."""
    x, y = np.meshgrid(CELL_X, CELL_Y)
    inside = where(x, y)[..., None]
    return jnp.asarray(np.where(inside, [dug + depth, dug, 0.0], 0.0), jnp.float32)  # in epoch 0


def bekker_load(z, wheel):
    """Bekker's rigid-wheel load W = (3 - n)/3 b k sqrt(D) z^(n + 1/2) of one slice of ``wheel``."""
    k = P.soil.k_c / LAYOUT.wheel_width[wheel] + P.soil.k_phi
    return (3 - N) / 3 * LAYOUT.slice_width[wheel] * k * np.sqrt(2 * LAYOUT.radius[wheel]) * z ** (N + 0.5)


def bekker_resistance(z, wheel):
    """Bekker's R_c = b k z^(n+1)/(n+1), written through the load: R_c / W = 3/((3-n)(n+1)) sqrt(z/D)."""
    return bekker_load(z, wheel) * 3 / ((3 - N) * (N + 1)) * np.sqrt(z / (2 * LAYOUT.radius[wheel]))


def contact(depth, soil_map, velocity=(0.0, 0.0, 0.0), rolling=True):
    """Every slice at (0, 0), sunk ``depth`` into flat ground, heading +x (axle +y), moving at
    ``velocity``, with its view of ``soil_map`` from there; its wheel spinning at the rolling speed of its
    forward motion (no slip) if ``rolling``."""
    centre = jnp.stack([jnp.zeros(E), jnp.zeros(E), jnp.asarray(LAYOUT.radius - depth, jnp.float32)])
    vel = jnp.tile(jnp.asarray(velocity, jnp.float32)[:, None], (1, E))
    spin = jnp.asarray(velocity[0] / LAYOUT.radius if rolling else np.zeros(E), jnp.float32)
    return contact_forces(
        P,
        vehicle_geometry(P),
        InclinedPlane(0.0, 0.0),
        centre,
        jnp.tile(jnp.array([[0.0], [1.0], [0.0]]), (1, E)),
        vel,
        jnp.zeros((3, E)),
        spin,
        jnp.full(E, 0.5),
        soil.soil_view(
            soil_map,
            0.0,
            jnp.zeros((2, E)),
            jnp.tile(jnp.array([[1.0], [0.0]]), (1, E)),
            jnp.tile(jnp.array([[0.0], [1.0]]), (1, E)),
            LAYOUT.patch_length,
            LAYOUT.slice_width,
        ),
    )


def test_first_pass_pays_bekkers_compaction_resistance():
    """Rolling forward into virgin soil at the drum's static sinkage z0 = 9 cm: the load is Bekker's
    and the ground pushes back with R_c = 0.8 sqrt(z/D) W (n = 1/2), 0.19 of the load."""
    c = contact(0.09, soil.empty_soil_map(), velocity=(0.5, 0.0, 0.0))
    fn, fx = np.asarray(c.normal_force), np.asarray(c.force[0])
    np.testing.assert_allclose(fn[DRUM], bekker_load(0.09, DRUM), rtol=1e-4)
    np.testing.assert_allclose(-fx[DRUM], bekker_resistance(0.09, DRUM), rtol=1e-4)
    assert bekker_resistance(0.09, DRUM).sum() / bekker_load(0.09, DRUM).sum() == pytest.approx(
        0.19, abs=0.005
    )


def test_second_pass_in_the_same_rut_pays_nothing_and_is_carried_at_the_rut_depth():
    """Soil already pressed to 9 cm: the same slice at 9 cm yields no further, so it pays no compaction,
    and it is carried with the load that made the rut (the reload line meets the virgin curve there)."""
    c = contact(0.09, pressed(0.09), velocity=(0.5, 0.0, 0.0))
    np.testing.assert_allclose(np.asarray(c.normal_force)[DRUM], bekker_load(0.09, DRUM), rtol=1e-4)
    assert np.abs(np.asarray(c.force[0])).max() < 1e-5 * bekker_resistance(0.09, DRUM).sum()
    # 1 cm above its rut's floor the slice rides the elastic reload line, Wong's k_u = A_u z_u over the
    # contact area b sqrt(D z_u): 12.3 kN less per slice, stiffer than the virgin curve (2 kN per cm)
    up = np.asarray(contact(0.08, pressed(0.09)).normal_force)[DRUM]
    b, d = LAYOUT.slice_width[DRUM], 2 * LAYOUT.radius[DRUM]
    k_reload = P.soil.unload_modulus_au * 0.09 * b * np.sqrt(d * 0.09)
    np.testing.assert_allclose(up, bekker_load(0.09, DRUM) - 0.01 * k_reload, rtol=1e-3)
    assert np.all(up < bekker_load(0.08, DRUM))


def test_a_rear_wheel_in_the_drums_track_pays_only_for_the_deeper_part():
    """A tyre slice sinking 10 cm into the drum's 6 cm track pays Bekker's work from 6 to 10 cm only:
    R = R_c(z) [1 - (z_prev / z)^(n + 1)] = 0.535 R_c(10 cm)."""
    c = contact(0.10, pressed(0.06), velocity=(0.5, 0.0, 0.0))
    share = 1 - (0.06 / 0.10) ** (N + 1)
    assert share == pytest.approx(0.535, abs=0.001)
    np.testing.assert_allclose(
        -np.asarray(c.force[0])[TYRE], share * bekker_resistance(0.10, TYRE), rtol=1e-4
    )


def test_reversing_into_its_own_rut_gets_no_forward_push():
    """The rut behind the drum (pressed to its 9 cm, x < 0.1 m), virgin soil ahead. Backing into the
    rut, the soil there has nothing left to give: no force along the travel at all (the law charged
    against the slice's velocity pushed it forward with the full R_c). Driving forward again from the
    same place into virgin soil pays R_c."""
    rut = pressed(0.09, lambda x, y: x < 0.1)
    back = contact(0.09, rut, velocity=(-0.3, 0.0, 0.0))
    assert np.abs(np.asarray(back.force[0])[DRUM]).max() < 1e-4 * bekker_resistance(0.09, DRUM).max()
    ahead = contact(0.09, rut, velocity=(0.3, 0.0, 0.0))
    np.testing.assert_allclose(-np.asarray(ahead.force[0])[DRUM], bekker_resistance(0.09, DRUM), rtol=1e-4)


def test_a_dug_hole_carries_the_drum_at_its_floor_and_its_wall_resists():
    """A drum that has spun in place dug its column 3 z0 deep (Lyasko's full slip, 4 z0 in all) and
    pressed it z0 = 9 cm below that. At 36 cm it carries the load that pressed it, as at 9 cm on virgin
    soil: dug soil is gone, not compacted. Digging 3 cm deeper under it cuts into the pressed soil (the
    floor stays at 36 cm) and only lowers what it carries (were the hole recorded as pressed to 36 cm,
    deepening it would lift the drum out). Driving on out of the hole
    into undug soil pays Bekker's resistance of the whole 36 cm: 0.38 of the load."""
    hole = pressed(0.09, lambda x, y: x < 0.1, dug=0.27)
    c = contact(0.36, hole, velocity=(0.3, 0.0, 0.0))
    np.testing.assert_allclose(np.asarray(c.normal_force)[DRUM], bekker_load(0.09, DRUM), rtol=1e-4)
    deeper = contact(0.36, pressed(0.06, lambda x, y: x < 0.1, dug=0.30))
    assert np.all(np.asarray(deeper.normal_force)[DRUM] < np.asarray(c.normal_force)[DRUM])
    load = bekker_load(0.09, DRUM)
    resistance = load * 3 / ((3 - N) * (N + 1)) * np.sqrt(0.36 / (2 * LAYOUT.radius[DRUM]))
    np.testing.assert_allclose(-np.asarray(c.force[0])[DRUM], resistance, rtol=1e-4)
    assert resistance.sum() / load.sum() == pytest.approx(0.38, abs=0.005)
    # along its own trench (dug and pressed ahead too) it pays nothing
    trench = contact(0.36, pressed(0.09, dug=0.27), velocity=(0.3, 0.0, 0.0))
    assert np.abs(np.asarray(trench.force[0])[DRUM]).max() < 1e-4 * resistance.max()


def _implicit_run(force_ratio, seconds=10.0, dt=0.01, mass=10_000.0, resistance=50_000.0):
    """A body of ``mass`` (kg) from rest under a push of ``force_ratio`` x the resistance, through the
    linearly-implicit update the model makes, v' = (m v + dt F) / (m + dt c(v)) with the resistance's
    stick damping c: (speeds, displacement)."""
    v, x, speeds = 0.0, 0.0, []
    for _ in range(round(seconds / dt)):
        c = float(stick_damping(resistance, v, P.traction.stick_speed_mps))
        v = (mass * v + dt * force_ratio * resistance) / (mass + dt * c)
        x += v * dt
        speeds.append(v)
    return np.array(speeds), x


def test_a_thrust_deficit_stalls_and_a_surplus_moves():
    """Resistance is a reaction up to R, not a damper: 5 % short of it, a body stays (creep under the
    stick band's v_stick F / R < 1 mm/s, under 1 cm in 10 s); 5 % over it, it moves off. The lagged
    stick damping (c from the last speed) costs the breakaway a delay: the update's continuous form
    m dv + dt R dv / v = (F - R) dt gives m v + dt R ln(v / v_stick) = (F - R) t, here 1.6 s of the
    10 s (x 20 less at a surplus of the whole R)."""
    speeds, x = _implicit_run(0.95)
    assert speeds.max() < 1e-3 and x < 0.01
    assert speeds.max() <= 0.95 * P.traction.stick_speed_mps * (1 + 1e-6)
    speeds, x = _implicit_run(1.05)
    m, dt, r, v_s = 10_000.0, 0.01, 50_000.0, P.traction.stick_speed_mps
    v = speeds[-1]
    assert m * v + dt * r * np.log(v / v_s) == pytest.approx(0.05 * r * 10.0, rel=0.01)
    assert x > 8.0  # against 12.5 m under a constant force of 0.05 R


def test_wongs_bulldozing_resistance_by_hand():
    """Wong's R_b = b (0.67 c z K_pc + 0.5 z^2 gamma K_pgamma), K_pc = (N_c - tan phi) cos^2 phi,
    K_pgamma = (2 N_gamma / tan phi + 1) cos^2 phi, for the wet clay (c 4.14 kPa, phi 13 deg, gamma
    18 kN/m^3) at 20 cm over a 1 m face; and Terzaghi's N_c = (N_q - 1) cot phi at 13 deg, with
    N_q = exp(2 (3 pi/4 - phi/2) tan phi) / (2 cos^2(45 deg + phi/2))."""
    phi = np.radians(13.0)
    n_q = np.exp(2 * (3 * np.pi / 4 - phi / 2) * np.tan(phi)) / (2 * np.cos(np.pi / 4 + phi / 2) ** 2)
    assert (n_q - 1) / np.tan(phi) == pytest.approx(P.soil.bearing_nc, abs=0.01)
    k_pc = (11.41 - np.tan(phi)) * np.cos(phi) ** 2
    k_pg = (2 * 1.16 / np.tan(phi) + 1) * np.cos(phi) ** 2
    by_hand = 0.67 * 4.14e3 * 0.2 * k_pc + 0.5 * 0.2**2 * 18e3 * k_pg
    assert float(bulldozing_resistance(P, 0.2, 1.0)) == pytest.approx(by_hand, rel=1e-5)
    assert by_hand == pytest.approx(9.66e3, rel=0.01)
    assert float(bulldozing_resistance(P, 0.0, 1.0)) == 0.0


def test_a_sunk_drum_bulldozes_sideways_into_virgin_soil_not_into_its_rut():
    """The drum sunk 20 cm in its own rut (pressed under it and to its right, y < 0.1 m): sliding left
    (+y) its slices push the virgin soil beside them, each with R_b over its submerged chord; sliding
    right, into the pressed soil, they push nothing."""
    rut = pressed(0.2, lambda x, y: y < 0.1)
    left = contact(0.2, rut, velocity=(0.0, 0.2, 0.0))
    right = contact(0.2, rut, velocity=(0.0, -0.2, 0.0))
    radius = LAYOUT.radius[DRUM]
    by_hand = np.asarray(bulldozing_resistance(P, 0.2, submerged_chord(0.2, radius)))
    assert submerged_chord(0.2, 0.8) == pytest.approx(2 * np.sqrt(0.2 * 1.4))
    slip_law = lambda c: np.asarray(c.tangential_force[1])  # noqa: E731
    np.testing.assert_allclose((slip_law(left) - np.asarray(left.force[1]))[DRUM], by_hand, rtol=1e-4)
    assert np.abs(np.asarray(right.force[1]) - slip_law(right))[DRUM].max() < 1e-4 * by_hand.max()


def test_the_map_keeps_the_deepest_press_and_dig_and_drops_what_falls_off_it():
    m = soil.empty_soil_map()
    points = jnp.asarray([[[0.03], [50.0]], [[0.03], [0.0]]], jnp.float32)  # (2, E=2, K=1): on, off the map
    m = soil.press_soil(m, points, jnp.asarray([[0.2, 0.3], [0.05, 0.1]], jnp.float32), 0.0)
    deeper_dig_only = jnp.asarray([[0.1, 0.3], [0.07, 0.1]], jnp.float32)
    m = soil.press_soil(m, points, deeper_dig_only, 0.0)
    assert float(m[..., soil.FLOOR].max()) == pytest.approx(0.2)
    assert float(m[..., soil.DUG].max()) == pytest.approx(0.07)
    assert int((m[..., : soil.EPOCH] > 0).any(-1).sum()) == 1
    at = jnp.asarray([[0.05, 100.0], [0.05, 0.0]], jnp.float32)  # the cell's centre, and off the map
    np.testing.assert_allclose(np.asarray(soil.soil_depth_at(m, at, 0.0)), [[0.2, 0.0], [0.07, 0.0]])


def test_a_new_epoch_is_virgin_soil_and_presses_from_scratch():
    """A reset starts a new epoch of the map instead of clearing it: the old rut reads as virgin soil,
    and a shallower press in the new epoch is what the cell holds, not the old, deeper one."""
    old = soil.press_soil(
        soil.empty_soil_map(), jnp.zeros((2, 1, 1)), jnp.asarray([[0.3], [0.1]], jnp.float32), 0.0
    )
    at = jnp.asarray([[0.05], [0.05]], jnp.float32)
    np.testing.assert_allclose(np.asarray(soil.soil_depth_at(old, at, 0.0))[:, 0], [0.3, 0.1])
    np.testing.assert_array_equal(np.asarray(soil.soil_depth_at(old, at, 1.0)), 0.0)
    new = soil.press_soil(old, jnp.zeros((2, 1, 1)), jnp.asarray([[0.1], [0.0]], jnp.float32), 1.0)
    np.testing.assert_allclose(np.asarray(soil.soil_depth_at(new, at, 1.0))[:, 0], [0.1, 0.0])


def test_every_pit_of_the_three_sets_fits_on_the_map():
    """Every scenario's pit, plus the drum's reach beyond its rim, lies on the fixed map."""
    for name in ("train", "interp", "extrap"):
        pits = scenario_set(name)
        assert max(s.a_m for s in pits) <= soil.LARGEST_PIT_A_M
        assert max(s.b_m for s in pits) <= soil.LARGEST_PIT_B_M
    assert soil.NX * soil.CELL_M >= 2 * soil.HALF_X_M and soil.NY * soil.CELL_M >= 2 * soil.HALF_Y_M
