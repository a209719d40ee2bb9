"""The calibration knobs as data: one compiled program for every knob value, the same machine as the
preset with those values, and the physics each knob is there to move."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.experiments.checks.simulate import uniform_terrain
from mudpit.terrain.pit import InclinedPlane, PitShape
from mudpit.vehicle.contact import depth_fraction, soil_moduli_scale
from mudpit.vehicle.geometry import static_axle_loads, vehicle_geometry
from mudpit.vehicle.model import Command, init_state, step
from mudpit.vehicle.params import DriveParams, SoilParams, VehicleParams
from mudpit.vehicle.tuning import drive_loop_limits, drive_tractive_limits, vehicle_tuning

P = VehicleParams()
#: A 20 % grade of wet clay with plenty of adhesion: grade resistance 0.196 W plus the clay's compaction
#: resistance ~0.19 W, so only the torque limit decides whether the machine climbs it.
GRADE = uniform_terrain(0.7, 0.0, 0.2)
#: The same clay level: at rest on the grade the drum carries less than its flat-ground share and rides
#: the reload line of the deeper rut it was placed in, so Bekker's static law is read on the flat.
FLAT = uniform_terrain(0.7)
MOVED = P.replace(
    drive=DriveParams(tractive_fraction=0.36, drum_torque_share=0.5),
    soil=SoilParams(moduli_scale=1.4, mu_softening_exponent=1.2),
)


@functools.partial(jax.jit, static_argnames=("params",))
def climb(terrain, params, tuning, speed_mps):
    """Settle on ``terrain`` heading +y (up the grade), then drive 4 s at ``speed_mps``: sensors per step."""
    start = init_state(terrain, params, heading_rad=np.pi / 2, settle_seconds=2.0, tuning=tuning)
    command = Command(jnp.float32(0.0), jnp.asarray(speed_mps, jnp.float32))

    def body(s, _):
        return step(s, command, terrain, params, tuning)

    return jax.lax.scan(body, start, None, length=40)[1]


@pytest.fixture(scope="module")
def runs():
    """Climbs at several knob points, all through the program compiled for the default parameters."""
    points = {
        "default": vehicle_tuning(P),
        "moved": vehicle_tuning(MOVED),
        "weak": vehicle_tuning(P.replace(drive=DriveParams(tractive_fraction=0.30))),
        "strong": vehicle_tuning(P.replace(drive=DriveParams(tractive_fraction=0.60))),
        "firm": vehicle_tuning(P.replace(soil=SoilParams(moduli_scale=2.0))),
    }
    out = {name: climb(GRADE, P, t, 1.0) for name, t in points.items()}
    out["firm-at-rest"] = climb(FLAT, P, points["firm"], 0.0)
    out["default-at-rest"] = climb(FLAT, P, points["default"], 0.0)
    return out, climb._cache_size()


def test_every_knob_value_runs_in_one_compiled_program(runs):
    assert runs[1] == 1


def test_the_tuning_of_a_preset_is_that_preset(runs):
    """Knobs passed as data give the machine whose parameters hold them (to float32 rounding)."""
    out, _ = runs
    static = climb(GRADE, MOVED, None, 1.0)
    for name in ("drum_pos", "spin", "drum_sinkage"):
        np.testing.assert_allclose(
            np.asarray(getattr(out["moved"], name)), np.asarray(getattr(static, name)), rtol=1e-4, atol=1e-4
        )


def test_default_tuning_derives_the_static_load_split():
    t = vehicle_tuning(P)
    front, rear = static_axle_loads(P)
    assert float(t.drum_torque_share) == pytest.approx(front / (front + rear), rel=1e-6)
    drum, rear_axle = drive_tractive_limits(P)
    assert float(drum + rear_axle) == pytest.approx(0.45 * (front + rear), rel=1e-6)
    torque, gain = drive_loop_limits(P, vehicle_geometry(P), vehicle_tuning(MOVED))
    radius = vehicle_geometry(P).wheel_radius
    # share 0.5: the drum drive carries as much tractive effort as both rear wheels together
    assert float(torque[0] / radius[0]) == pytest.approx(float((torque[1] + torque[2]) / radius[1]), rel=1e-6)
    # the loop reaches its limit at 0.1 m/s of rolling-speed error
    np.testing.assert_allclose(np.asarray(gain) * 0.1 / radius, np.asarray(torque), rtol=1e-6)


def test_tractive_fraction_decides_a_climb_that_traction_allows(runs):
    """0.30 of the weight cannot lift the machine up 0.196 W of grade against ~0.19 W of compaction
    resistance; 0.60 can, with adhesion 0.7 to spare."""
    out, _ = runs
    gained = {k: float(out[k].drum_pos[-1, 1] - out[k].drum_pos[0, 1]) for k in ("weak", "strong")}
    assert gained["strong"] > 2.0 and gained["weak"] < 0.5


def test_moduli_scale_sets_the_static_sinkage(runs):
    """n = 0.5: Bekker's load is linear in sinkage, so twice the moduli halve the static sinkage (at rest
    on the flat)."""
    out, _ = runs
    ratio = float(out["firm-at-rest"].drum_sinkage[-1] / out["default-at-rest"].drum_sinkage[-1])
    assert ratio == pytest.approx(0.5, rel=0.05)


def test_wetness_link_is_exactly_off_at_exponent_zero():
    mu = jnp.array([0.3, 0.52, 0.7])
    t = vehicle_tuning(P.replace(soil=SoilParams(moduli_scale=1.3)))
    np.testing.assert_array_equal(np.asarray(soil_moduli_scale(P, t, mu)), np.float32(1.3))
    linked = vehicle_tuning(P.replace(soil=SoilParams(mu_softening_exponent=2.0)))
    np.testing.assert_allclose(
        np.asarray(soil_moduli_scale(P, linked, jnp.array([0.37, 0.68]))),
        [(0.37 / 0.52) ** 2, (0.68 / 0.52) ** 2],
        rtol=1e-6,
    )


def test_bottom_link_softens_the_moduli_geometrically_in_depth():
    """Hand calculation on a 1 m pit (b_m 3 m): the ground at rho^2 = 0, 0.5, 1.44 lies 1, 0.5, 0 of the
    pit depth below the rim, and with a bottom ratio of 0.25 the moduli there are 0.25^f = 0.25, 0.5, 1
    times the rim's; on a plane (no bottom) and at the default ratio 1 the link is off."""
    pit = PitShape(depth_m=jnp.float32(1.0), a_m=jnp.float32(4.0), b_m=jnp.float32(3.0))
    y = jnp.array([0.0, 3.0 * np.sqrt(0.5), 3.6])
    ground_z = pit.height_and_gradient(jnp.stack([jnp.zeros(3), y], -1))[0]
    frac = depth_fraction(pit, ground_z)
    np.testing.assert_allclose(np.asarray(frac), [1.0, 0.5, 0.0], atol=1e-6)
    soft = vehicle_tuning(P.replace(soil=SoilParams(moduli_scale=1.2, bottom_moduli_ratio=0.25)))
    mu = jnp.full(3, 0.52)
    np.testing.assert_allclose(np.asarray(soil_moduli_scale(P, soft, mu, frac)), [0.3, 0.6, 1.2], rtol=1e-6)
    np.testing.assert_array_equal(
        np.asarray(depth_fraction(InclinedPlane(0.0, 0.2), jnp.array([-1.0]))), [0.0]
    )
    np.testing.assert_array_equal(
        np.asarray(soil_moduli_scale(P, vehicle_tuning(P), mu, frac)), np.float32(1.0)
    )
    with pytest.raises(ValueError, match="bottom_moduli_ratio"):
        SoilParams(bottom_moduli_ratio=0.2)
