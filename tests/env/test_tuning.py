"""The knobs and the start pose at the environment's level: a retuned world compiles nothing, its starts
are settled under its own knobs, and the start pose puts the machine where it says."""

import dataclasses

import jax
import numpy as np
import pytest

from mudpit.env.config import EnvConfig
from mudpit.env.functional import make_params, reset_to
from mudpit.env.params import _settled_starts, retune, start_drum_lead_m
from mudpit.terrain.pit import PitShape
from mudpit.vehicle.geometry import vehicle_geometry
from mudpit.vehicle.tuning import vehicle_tuning

DRUM_RADIUS_M = 0.8  # Table 1


@pytest.fixture(scope="module")
def firm(params):
    """The shared bank's world with twice the soil moduli, retuned in place."""
    firm_vehicle = params.vehicle.replace(soil=dataclasses.replace(params.vehicle.soil, moduli_scale=2.0))
    retune(params, params.tuning)  # the suite drops compiled programs between modules: warm it again
    settles = _settled_starts._cache_size()
    return retune(params, vehicle_tuning(firm_vehicle)), _settled_starts._cache_size() - settles


def test_retune_settles_again_without_compiling(params, firm):
    retuned, new_programs = firm
    assert new_programs == 0
    assert float(retuned.tuning.moduli_scale) == 2.0
    assert float(params.tuning.moduli_scale) == pytest.approx(params.vehicle.soil.moduli_scale)


def test_retune_to_the_same_knobs_reproduces_the_starts_exactly(params):
    same = retune(params, params.tuning)
    for a, b in zip(jax.tree.leaves(same.start_state), jax.tree.leaves(params.start_state), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_retuned_starts_sink_as_their_soil_says(params, firm):
    """n = 0.5: the static sinkage goes as 1/moduli, exactly on the two wide, shallow pits (nearly flat
    under the drum); in the two deep ones the drum also rests on the curved bowl, less simply (ratios
    0.46 and 0.65 on the soil that keeps its deepest press), but firmer soil still sinks less."""
    ratio = np.asarray(firm[0].start_sensors.drum_sinkage) / np.asarray(params.start_sensors.drum_sinkage)
    np.testing.assert_allclose(ratio[:2], params.vehicle.soil.moduli_scale / 2.0, rtol=0.01)
    assert np.all(ratio[2:] < 1.0)


def test_the_step_uses_the_retuned_knobs(params, firm, jstep):
    """A step of the retuned world keeps its firmer soil (sinks less than the default world's step)."""
    sinks = []
    for p in (params, firm[0]):
        _, state = reset_to(p, 2, 0)
        _, state, _, _ = jstep(p, state, np.zeros(2, np.float32))
        sinks.append(float(state.sensors.drum_sinkage))
    assert sinks[1] < 0.6 * sinks[0]


def test_retune_refuses_what_is_not_one_tuning(params):
    with pytest.raises(ValueError, match="VehicleTuning"):
        retune(params, {"moduli_scale": 2.0})
    batched = jax.tree.map(lambda x: np.stack([x, x]), params.tuning)
    with pytest.raises(ValueError, match="scalar"):
        retune(params, batched)


def test_start_pose_puts_the_machine_centre_of_mass_over_the_pit_centre(params):
    def drum_start(pose):
        posed = make_params(params.bank.scenarios, EnvConfig(start_pose=pose), params.vehicle, 1)
        return np.asarray(posed.start_sensors.drum_pos)[:, 0]

    lead = vehicle_geometry(params.vehicle).drum_ahead_of_cg_m
    assert lead == pytest.approx(1.10, abs=0.01)  # Tables 1 and 3: 14.6 t front, 8.05 t rear body
    drum_default, drum_cg = drum_start("drum-over-centre"), drum_start("cg-over-centre")
    np.testing.assert_allclose(drum_default[:, :2], 0.0, atol=0.05)
    # heading +y: in the three wide pits the drum stands ``lead`` up the front wall (pitch shortens it by
    # a few centimetres)
    b_m = np.asarray(params.bank.b_m)
    wide = b_m - DRUM_RADIUS_M >= lead
    assert wide.tolist() == [True, True, True, False]
    np.testing.assert_allclose(drum_cg[:, 0], 0.0, atol=0.05)
    np.testing.assert_allclose(drum_cg[wide, 1], lead, atol=0.08)
    # the hardest pit (b_m 1.0 m) is too narrow: the drum is placed one radius inside the rim, 0.2 m up
    # the wall, and a 1.6 m drum in a 2 m wide bowl settles back to its bottom
    assert np.all(drum_cg[:, 1] <= b_m - DRUM_RADIUS_M + 0.02)
    np.testing.assert_allclose(drum_cg[~wide, 1], 0.0, atol=0.05)


def test_start_lead_keeps_the_drum_a_radius_inside_the_rim_along_the_heading():
    pit = PitShape(depth_m=0.5, a_m=4.0, b_m=2.0)
    lead = lambda heading: float(start_drum_lead_m(pit, heading, 1.10, DRUM_RADIUS_M))  # noqa: E731
    assert lead(np.pi / 2) == pytest.approx(1.10)  # 2.0 - 0.8 = 1.2 leaves the full lead
    assert lead(np.pi / 2) == pytest.approx(lead(-np.pi / 2))
    narrow = PitShape(depth_m=0.5, a_m=1.5, b_m=1.5)
    assert float(start_drum_lead_m(narrow, np.pi / 2, 1.10, DRUM_RADIUS_M)) == pytest.approx(0.7)
    # along the diagonal of the 4 x 2 ellipse: rim at 1 / sqrt(1/32 + 1/8) = 2.53 m
    assert lead(np.pi / 4) == pytest.approx(1.10)
    tiny = PitShape(depth_m=0.5, a_m=0.7, b_m=0.7)  # rim inside one drum radius: no lead at all
    assert float(start_drum_lead_m(tiny, 0.3, 1.10, DRUM_RADIUS_M)) == 0.0


def test_unknown_start_pose_is_refused():
    with pytest.raises(ValueError, match="start_pose"):
        EnvConfig(start_pose="rear-over-centre")
