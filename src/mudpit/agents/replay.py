"""A fixed-size replay buffer as a pytree ring buffer, for the off-policy baselines (SAC, DDPG).

The buffer is three arrays-of-transitions plus two counters, all JAX arrays, so it lives inside the
training state: it is jitted with the update, ``vmap``-ed over seeds (one independent buffer per seed,
leading axis on every leaf) and saved in a checkpoint like any other pytree. The capacity is the
leading size of the storage arrays, i.e. static; the write position and the fill level are traced.

A transition stores ``discount`` rather than ``done``: 0 where the episode truly terminated (success,
failure and, by default, the timeout) and 1 where it was cut by a bootstrapped time limit, with
``next_obs`` the observation *before* the environment's auto-reset. The TD target
r + gamma * discount * Q'(next_obs, .) is then right under either timeout semantics.

The ring buffer is a few lines of ``.at[].set`` and ``randint``; a library (flashbax) would bring its own
state type and a second checkpoint format for the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Transition:
    """One (s, a, r, gamma-mask, s') record; leaves may carry leading batch axes."""

    obs: jax.Array  # (..., obs_dim)
    action: jax.Array  # (..., action_dim), the action actually sent to the environment
    reward: jax.Array  # (...)
    discount: jax.Array  # (...) 0 on a true termination, 1 otherwise (truncation included)
    next_obs: jax.Array  # (..., obs_dim), before auto-reset


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ReplayBuffer:
    """Storage of ``capacity`` transitions (leaves (capacity, ...)), next write slot and fill level."""

    storage: Transition
    insert_at: jax.Array  # () int32: slot the next transition goes to
    size: jax.Array  # () int32: number of valid transitions, saturates at the capacity

    @property
    def capacity(self) -> int:
        return int(self.storage.reward.shape[-1])


def replay_init(capacity: int, obs_dim: int, action_dim: int) -> ReplayBuffer:
    """An empty buffer of ``capacity`` float32 transitions."""
    if capacity < 1:
        raise ValueError(f"replay capacity must be a positive number of transitions, got {capacity}")
    zeros = lambda *shape: jnp.zeros((capacity, *shape), jnp.float32)  # noqa: E731
    storage = Transition(
        obs=zeros(obs_dim),
        action=zeros(action_dim),
        reward=zeros(),
        discount=zeros(),
        next_obs=zeros(obs_dim),
    )
    return ReplayBuffer(storage=storage, insert_at=jnp.int32(0), size=jnp.int32(0))


def replay_add(buffer: ReplayBuffer, batch: Transition) -> ReplayBuffer:
    """Write a batch of transitions (leaves (n, ...)) at the write slot, wrapping around the end.

    When the buffer is full the oldest transitions are overwritten first (FIFO). A batch larger than the
    capacity is refused: it would overwrite its own first entries in one write.
    """
    n = batch.reward.shape[0]
    if n > buffer.capacity:
        raise ValueError(f"a batch of {n} transitions does not fit a replay buffer of {buffer.capacity}")
    slots = (buffer.insert_at + jnp.arange(n)) % buffer.capacity
    write = lambda store, new: store.at[slots].set(new.astype(store.dtype))  # noqa: E731
    storage = jax.tree.map(write, buffer.storage, batch)
    return ReplayBuffer(
        storage=storage,
        insert_at=((buffer.insert_at + n) % buffer.capacity).astype(jnp.int32),
        size=jnp.minimum(buffer.size + n, buffer.capacity).astype(jnp.int32),
    )


def replay_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """``batch_size`` transitions drawn uniformly, with replacement, from the valid part of the buffer.

    The caller must not sample an empty buffer (the training loops start updating only after
    ``learning_starts`` transitions); with ``size`` = 0 every index would be slot 0.
    """
    index = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda store: store[index], buffer.storage)
