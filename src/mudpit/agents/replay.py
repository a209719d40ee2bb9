"""A fixed-size replay buffer as a pytree ring buffer, for the off-policy baselines (SAC, DDPG).

The buffer is a pytree of storage arrays plus two counters, all JAX arrays, so it lives inside the
training state: it is jitted with the update, ``vmap``-ed over seeds (one independent buffer per seed,
a leading axis on every leaf) and saved in a checkpoint like any other pytree. It stores any pytree of
arrays, one item per transition (the learners store :class:`mudpit.agents.training.Transition`, whose
``discount`` is 0 on a true termination and 1 on a bootstrapped truncation, and whose ``next_obs`` is
the observation before the auto-reset: the TD target r + gamma * discount * Q'(next_obs, .) is then right
under either timeout semantics). The capacity is the leading size of the storage, i.e. static; the
write position and the fill level are traced.

A ring buffer is a few lines of ``.at[].set`` and ``randint``; a library for it (flashbax) would bring
its own state type into the checkpoint for the same few lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ReplayBuffer:
    """``storage``: the item pytree with leaves (capacity, ...); next write slot; fill level."""

    storage: Any
    insert_at: jax.Array  # () int32: slot the next transition goes to
    size: jax.Array  # () int32: number of valid transitions, saturates at the capacity

    @property
    def capacity(self) -> int:
        return int(jax.tree.leaves(self.storage)[0].shape[0])


def replay_init(item: Any, capacity: int) -> ReplayBuffer:
    """An empty buffer of ``capacity`` items shaped and typed like ``item`` (one transition, unbatched)."""
    if capacity < 1:
        raise ValueError(f"replay capacity must be a positive number of transitions, got {capacity}")
    storage = jax.tree.map(lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), item)
    return ReplayBuffer(storage=storage, insert_at=jnp.int32(0), size=jnp.int32(0))


def replay_add(buffer: ReplayBuffer, batch: Any) -> ReplayBuffer:
    """Write a batch of items (leaves (n, ...)) at the write slot, wrapping around the end.

    When the buffer is full the oldest items are overwritten first (FIFO). A batch larger than the
    capacity is refused: it would overwrite its own first entries in one write.
    """
    n = jax.tree.leaves(batch)[0].shape[0]
    if n > buffer.capacity:
        raise ValueError(f"a batch of {n} transitions does not fit a replay buffer of {buffer.capacity}")
    slots = (buffer.insert_at + jnp.arange(n)) % buffer.capacity
    write = lambda store, new: store.at[slots].set(new.astype(store.dtype))  # noqa: E731
    return ReplayBuffer(
        storage=jax.tree.map(write, buffer.storage, batch),
        insert_at=((buffer.insert_at + n) % buffer.capacity).astype(jnp.int32),
        size=jnp.minimum(buffer.size + n, buffer.capacity).astype(jnp.int32),
    )


def replay_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Any:
    """``batch_size`` items drawn uniformly, with replacement, from the valid part of the buffer.

    The learners sample only after ``learning_starts`` transitions; an empty buffer would give slot 0's
    zeros.
    """
    index = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda store: store[index], buffer.storage)
