"""The replay ring buffer: wrap-around, FIFO overwrite, sampling only what was written, vmap over seeds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.agents.replay import replay_add, replay_init, replay_sample
from mudpit.agents.training import Transition

ONE = Transition(
    obs=jnp.zeros(3),
    action=jnp.zeros(2),
    reward=jnp.float32(0.0),
    discount=jnp.float32(0.0),
    done=jnp.bool_(False),
    next_obs=jnp.zeros(3),
    info={"d_star": jnp.float32(0.0)},
)


def numbered(start, n: int) -> Transition:
    """n transitions whose every field encodes its serial number, so a read-back tells where it came from."""
    k = start + jnp.arange(n, dtype=jnp.float32)
    return Transition(
        obs=jnp.stack([k, -k, k], axis=-1),
        action=jnp.stack([k, k], axis=-1),
        reward=k,
        discount=jnp.ones(n),
        done=k % 2 == 0,
        next_obs=jnp.stack([k + 1, -k - 1, k + 1], axis=-1),
        info={"d_star": -k},
    )


def test_fill_then_wrap_overwrites_oldest_first():
    buf = replay_init(ONE, 5)
    buf = replay_add(buf, numbered(0, 3))
    assert int(buf.size) == 3 and int(buf.insert_at) == 3
    buf = replay_add(buf, numbered(3, 4))  # 3, 4 fill slots 3, 4; 5, 6 wrap onto slots 0, 1
    assert int(buf.size) == 5 and int(buf.insert_at) == 2
    np.testing.assert_array_equal(buf.storage.reward, [5, 6, 2, 3, 4])
    np.testing.assert_array_equal(buf.storage.next_obs[:, 0], [6, 7, 3, 4, 5])
    # a batch exactly the capacity replaces everything and leaves the write slot where it was
    buf = replay_add(buf, numbered(10, 5))
    assert int(buf.insert_at) == 2
    np.testing.assert_array_equal(np.sort(buf.storage.reward), [10, 11, 12, 13, 14])


def test_sampling_draws_only_written_transitions_uniformly():
    # serials start at 1, so an empty slot (all zeros) would show up as serial 0
    buf = replay_add(replay_init(ONE, 100), numbered(1, 10))
    batch = replay_sample(buf, jax.random.key(0), 20_000)
    serial = np.asarray(batch.reward)
    assert set(np.unique(serial).astype(int)) == set(range(1, 11))
    counts = np.bincount(serial.astype(int) - 1, minlength=10)
    # uniform: chi-square with 9 dof below its 99.9 % quantile, 27.9
    assert np.sum((counts - 2000.0) ** 2 / 2000.0) < 27.9
    # fields of one sample stay together (a row is one transition, not a mix)
    np.testing.assert_array_equal(batch.obs[:, 0], serial)
    np.testing.assert_array_equal(batch.next_obs[:, 0], serial + 1)
    np.testing.assert_array_equal(batch.done, serial % 2 == 0)
    np.testing.assert_array_equal(batch.info["d_star"], -serial)
    assert batch.done.dtype == bool


def test_vmapped_buffers_are_independent_per_seed():
    seeds = 3
    bufs = jax.vmap(lambda _: replay_init(ONE, 4))(jnp.arange(seeds))
    add = jax.jit(jax.vmap(replay_add))
    for start in (0, 3):  # 3 + 3 transitions into 4 slots: the second batch wraps
        bufs = add(bufs, jax.vmap(lambda s, start=start: numbered(10 * s + start, 3))(jnp.arange(seeds)))
    assert bufs.storage.reward.shape == (seeds, 4)
    for s in range(seeds):
        np.testing.assert_array_equal(bufs.storage.reward[s], 10 * s + np.array([4, 5, 2, 3]))
    keys = jax.random.split(jax.random.key(1), seeds)
    samples = jax.vmap(replay_sample, in_axes=(0, 0, None))(bufs, keys, 64)
    for s in range(seeds):
        assert set(np.asarray(samples.reward[s]).astype(int)) <= set(10 * s + np.arange(2, 6))


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match="positive"):
        replay_init(ONE, 0)
    with pytest.raises(ValueError, match="does not fit"):
        replay_add(replay_init(ONE, 4), numbered(0, 5))
