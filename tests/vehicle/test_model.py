import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.experiments.checks.simulate import constant_commands, rollout, settled, uniform_terrain
from mudpit.vehicle.geometry import static_axle_loads
from mudpit.vehicle.model import Command, initial_pose_state, settle, settle_with_sensors, step
from mudpit.vehicle.multibody import spd_solve
from mudpit.vehicle.params import VehicleParams

P = VehicleParams()
FLAT = uniform_terrain(0.5)


@pytest.fixture(scope="module")
def at_rest():
    return settled(FLAT, P, 0.0)


def test_spd_solve_matches_lapack():
    a = np.random.default_rng(0).normal(size=(8, 8))
    m = a @ a.T + 8 * np.eye(8)
    b = np.arange(8.0)
    np.testing.assert_allclose(
        np.asarray(spd_solve(jnp.asarray(m), jnp.asarray(b))), np.linalg.solve(m, b), rtol=1e-4
    )


def test_the_settled_record_is_the_last_settling_step_s():
    """settle_with_sensors carries the record through its scan: it is what one more step after the
    rest of the settling records, and its state is settle's."""
    start = initial_pose_state(P, FLAT.surface, (0.0, 0.0), 0.0)
    state, record = jax.jit(lambda s: settle_with_sensors(s, FLAT, P, 0.3))(start)
    before = jax.jit(lambda s: settle(s, FLAT, P, 0.2))(start)
    after, expected = jax.jit(lambda s: step(s, Command(jnp.float32(0.0), jnp.float32(0.0)), FLAT, P))(before)
    assert float(state.time) == 0.0
    for got, want in ((state.pos, after.pos), (record.drum_pos, expected.drum_pos)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=1e-5)
    np.testing.assert_allclose(np.asarray(record.normal_force), np.asarray(expected.normal_force), rtol=1e-3)
    assert float(jnp.sum(record.normal_force)) > 0.5 * sum(static_axle_loads(P))  # not a placeholder


def test_free_fall_accelerates_at_g_without_rotating():
    start = initial_pose_state(P, FLAT.surface, (0.0, 0.0), 0.0)
    start = dataclasses.replace(start, pos=start.pos + jnp.array([0.0, 0.0, 5.0]))
    _, s = rollout(start, constant_commands(5), FLAT, P)
    t = 0.5
    assert float(start.pos[2] - s.drum_pos[-1, 2]) == pytest.approx(
        0.5 * 9.81 * t**2 + 0.0, rel=0.02, abs=0.01
    )
    # placed pitched to the chord between the sunk drum and tyres; falling, it keeps that pitch
    assert abs(float(s.pitch[-1] - s.pitch[0])) < 1e-4 and abs(float(s.articulation[-1])) < 1e-5


def test_at_rest_it_stays_at_rest(at_rest):
    _, s = rollout(at_rest, constant_commands(100), FLAT, P)
    assert float(jnp.linalg.norm(s.drum_pos[-1] - s.drum_pos[0])) < 1e-3
    assert float(jnp.max(jnp.abs(s.drum_velocity_body))) < 1e-3


def test_same_inputs_same_numbers(at_rest):
    cmd = constant_commands(20, 600.0, 1.2)
    a = rollout(at_rest, cmd, FLAT, P)[1].drum_pos
    b = rollout(at_rest, cmd, FLAT, P)[1].drum_pos
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_halving_the_substep_changes_a_manoeuvre_by_little(at_rest):
    fine = P.replace(physics_dt_s=0.005)
    cmd = constant_commands(80, 900.0, 1.2)
    a = rollout(at_rest, cmd, FLAT, P)[1].drum_pos[-1]
    b = rollout(settled(FLAT, fine, 0.0), cmd, FLAT, fine)[1].drum_pos[-1]
    assert float(jnp.linalg.norm(a - b)) < 0.1  # over ~9 m of curved path


def test_vmap_equals_single_machines(at_rest):
    batch = jax.tree.map(lambda x: jnp.stack([x, x]), at_rest)
    cmds = Command(jnp.array([0.0, 800.0]), jnp.array([1.0, 0.5]))
    one_step = lambda s, c: step(s, c, FLAT, P)  # noqa: E731
    # jitted: run eagerly, the vmapped step dispatches its primitives one by one (about 2 min)
    out, _ = jax.jit(jax.vmap(one_step))(batch, cmds)
    one, _ = jax.jit(one_step)(at_rest, Command(jnp.float32(800.0), jnp.float32(0.5)))
    np.testing.assert_allclose(np.asarray(out.pos[1]), np.asarray(one.pos), atol=1e-6)


def test_nan_command_is_flagged_and_nothing_non_finite_propagates(at_rest):
    s, sensors = step(at_rest, Command(jnp.float32(0.0), jnp.float32(jnp.nan)), FLAT, P)
    assert bool(s.nonfinite) and bool(sensors.nonfinite)
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(s) if x.dtype != jnp.bool_)


def test_non_finite_state_is_caught(at_rest):
    broken = dataclasses.replace(at_rest, vel=jnp.array([jnp.inf, 0.0, 0.0]))
    s, _ = step(broken, Command(jnp.float32(0.0), jnp.float32(0.0)), FLAT, P)
    assert bool(s.nonfinite)


def test_bad_inputs_are_refused_with_clear_errors(at_rest):
    with pytest.raises(ValueError, match="scalar for one machine"):
        step(at_rest, Command(jnp.zeros(3), jnp.float32(0.0)), FLAT, P)
    with pytest.raises(ValueError, match="unknown vehicle parameter"):
        P.replace(wheel_base=3.0)
    with pytest.raises(ValueError, match="drum_slices"):
        VehicleParams(drum_slices=4)
    with pytest.raises(ValueError, match="physics_dt_s"):
        VehicleParams(physics_dt_s=0.03)


def test_dug_in_stall_at_10ms_does_not_chatter_or_creep(at_rest):
    """Full throttle on flat clay of adhesion 0.2: the wheels spin, dig the soil under them towards the
    full-slip sinkage, and the 0.38 W resistance of advancing out of that hole into virgin soil
    exceeds the 0.2 W of traction, so the machine stalls dug in. Recorded every 10 ms sub-step
    (control step = physics step), it must stay where it stalled (drift under 1 mm/s over the last
    10 s: the resistance is a reaction, not a damper) and its speed must not alternate from sub-step
    to sub-step (the reaction's stick band is integrated implicitly with the slip law)."""
    terrain = uniform_terrain(0.2)
    every_substep = P.replace(control_dt_s=P.physics_dt_s)
    _, s = rollout(at_rest, constant_commands(1200, 0.0, 1.667), terrain, every_substep)
    v = np.asarray(s.drum_velocity_body[-200:, 0], np.float64)
    assert float(s.drum_sinkage[-1]) > 0.25  # dug in: most of the way to 4 z0 = 0.36 m
    assert float(s.wheel_slip[-1, 0]) > 0.9
    drift = np.asarray(s.drum_pos[-1, :2] - s.drum_pos[-1001, :2], np.float64)
    assert np.linalg.norm(drift) < 0.01  # 10 s at under 1 mm/s
    assert np.abs(np.diff(v)).sum() < 1e-3  # total variation over the last 2 s: no chatter
