"""The student: PPO started from a privileged teacher's escapes (docs/beyond.md, "The teacher").

The recovery heuristic reads the pit (its axes, its depth) and the machine's pose; the student sees only
the observation a machine's sensors give (Eq. 7, or the extended observation, with or without a
history). Before its first PPO iteration the student

1. drives the teacher once through every pit of its training bank (the first heading sample, one jitted
   scan of T_max steps vmapped over the pits, no auto-reset) and keeps the steps of the episodes the
   teacher escaped: a failed demonstration would teach failing;
2. fits its actor's mean to the teacher's actions on those steps (behaviour cloning,
   :func:`behaviour_cloning_loss`) and its critic to their discounted returns under the learner's
   reward (:func:`discounted_returns`), ``bc_epochs`` passes of Adam;
3. then learns as PPO does (:class:`~mudpit.agents.ppo.PPO`), from that start, with the cloning loss
   on a minibatch of the same demonstrations beside each PPO minibatch's loss, weighted by
   ``bc_coef`` halving every ``bc_half_life_steps`` environment steps (the decaying auxiliary
   imitation term of DAPG, Rajeswaran et al., RSS 2018, whose weight lambda_0 lambda_1^k decays per
   iteration; a half-life in steps keeps its meaning at any budget and rollout size). With
   ``bc_states = "visited"`` the term clones instead the teacher's action at the states the student
   itself visits, the teacher shadowing each episode with its own memory (DAgger, Ross, Gordon and
   Bagnell, AISTATS 2011: the labels are where the student's errors have taken it, not only where
   the teacher would have been). ``bc_coef = 0`` is a start alone; both cloning losses are logged
   either way (``cloning_escapes``, ``cloning_visited``), so a run shows how far PPO carries the
   actor from the teacher.

Fitting the critic too is what keeps the first PPO updates from undoing the cloned actor: an untrained
critic's advantages are noise, and the clipped surrogate follows noise as readily as signal. The actor's
sigma stays at ``sigma_init``: the teacher acts deterministically, so its actions say nothing of how
widely to explore around them. Like Lee et al. (Science Robotics 2020) the student never reads what only
the teacher may: the pit's parameters enter the demonstrations, never the student's inputs (tested).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.ppo import PPO, PPOConfig, PPOState
from mudpit.agents.training import check_config_ranges
from mudpit.env.functional import EnvParams, MudPitEnv, reset_to, step_to

#: The teachers a student can learn from (privileged controllers of :mod:`mudpit.agents`).
TEACHERS = {"heuristic": RecoveryHeuristic}
#: The states the cloning term in PPO's loss labels (module docstring).
CLONING_STATES = ("escapes", "visited")


def teacher_key() -> jax.Array:
    """The key a teacher is asked with (the teachers act deterministically)."""
    return jax.random.PRNGKey(0)


@dataclass(frozen=True)
class StudentConfig(PPOConfig):
    """PPO's hyperparameters (Table A2, then ours) and the start from the teacher's escapes."""

    teacher: str = "heuristic"
    # Passes of the fit over every step of the teacher's episodes (672 fitting pits x T_max = 172k, the
    # failed episodes' and the steps after an end weighing nothing): 20 passes of 256 are 13k Adam steps
    # of a small MLP, well under a minute on a CPU; 0 skips the start and leaves plain PPO.
    bc_epochs: int = 20
    bc_minibatch_size: int = 256
    bc_learning_rate: float = 1e-3  # Adam's usual rate for a supervised fit of a small MLP
    # The cloning term kept in PPO's loss: its weight at the start (0: the start alone), beside a PPO
    # loss whose surrogate is of order 0.1 (normalised advantages), and its half-life in environment
    # steps (256k: one validation-study budget, a tenth of the paper's)
    bc_coef: float = 0.0
    bc_half_life_steps: float = 256_000.0
    # which states it labels: "escapes", the teacher's own escaped episodes (DAPG); "visited", the states
    # the student visits, labelled by the teacher shadowing the student's path (DAgger)
    bc_states: str = "escapes"
    # the escaped steps the cloning term samples from, drawn once: of the order of the escaped steps
    # themselves (the heuristic escapes about half the fitting pits, each in under T_max = 256 steps),
    # 1.2 MB of 9-D observations per seed in the checkpoint
    bc_buffer_size: int = 32_768

    def __post_init__(self):
        super().__post_init__()
        if self.teacher not in TEACHERS:
            raise ValueError(
                f"StudentConfig.teacher must be one of {', '.join(TEACHERS)}; got {self.teacher!r}"
            )
        if self.bc_states not in CLONING_STATES:
            raise ValueError(
                f"StudentConfig.bc_states must be one of {', '.join(CLONING_STATES)}; got {self.bc_states!r}"
            )
        check_config_ranges(
            self,
            positive=("bc_learning_rate", "bc_half_life_steps"),
            nonnegative=("bc_coef",),
            counts=("bc_minibatch_size", "bc_buffer_size"),
            nonnegative_counts=("bc_epochs",),
        )


def teacher_episodes(env_params: EnvParams, teacher) -> dict:
    """One episode of ``teacher`` per pit of the bank (heading sample 0): ``obs`` (n, T, d) the
    observation each action was taken on, ``action`` (n, T, 2), ``reward`` (n, T) the learner's
    reward, ``alive`` (n, T) the steps the episode took, ``escaped`` (n,)."""

    def episode(scenario):
        obs, state = reset_to(env_params, scenario)

        def body(carry, _):
            obs, state, tstate, done = carry
            action, tstate = teacher.act((), tstate, obs, teacher_key(), state, env_params)
            obs_next, state_next, reward, info = step_to(env_params, state, action)
            record = {
                "obs": obs,
                "action": action,
                "reward": reward,
                "alive": ~done,
                "success": info["success"],
            }
            ended = done | info["terminated"] | info["truncated"]
            return (obs_next, state_next, tstate, ended), record

        carry = (obs, state, teacher.init(teacher_key()), jnp.bool_(False))
        _, records = jax.lax.scan(body, carry, None, length=env_params.config.t_max)
        return records

    records = jax.vmap(episode)(jnp.arange(env_params.n_scenarios))
    escaped = jnp.any(records.pop("success") & records["alive"], axis=-1)
    return {**records, "escaped": escaped}


def discounted_returns(reward: jax.Array, alive: jax.Array, gamma: float) -> jax.Array:
    """G_t = sum_k gamma^k r_t+k over the steps the episode took ((..., T) arrays, 0 after its end)."""

    def back(g, x):
        r, a = x
        g = jnp.where(a, r + gamma * g, 0.0)
        return g, g

    _, g = jax.lax.scan(back, jnp.zeros(reward.shape[:-1]), (reward.T, alive.T), reverse=True)
    return g.T


def weighted_mean(x: jax.Array, weight: jax.Array) -> jax.Array:
    """Mean of ``x`` over the samples of weight 1 (weights 0 or 1: the kept steps); 0 when none is kept."""
    return jnp.sum(weight * x) / jnp.maximum(weight.sum(), 1.0)


def behaviour_cloning_loss(mean: jax.Array, teacher_action: jax.Array, weight: jax.Array) -> jax.Array:
    """Mean over the weighted samples of || mean - a_teacher ||^2."""
    return weighted_mean(jnp.sum((mean - teacher_action) ** 2, axis=-1), weight)


def demonstration_buffer(demos: dict, size: int, key: jax.Array) -> dict:
    """``size`` steps (observation, action, weight) drawn with replacement from the demonstrations'
    steps of weight 1 (all of weight 0 when the teacher escaped nothing). Its shape is the same
    whatever the bank, as every leaf of a training state's must be: an evaluation builds the state's
    template on other pits."""
    weight = demos["weight"]
    total = weight.sum()
    p = jnp.where(total > 0, weight / jnp.maximum(total, 1.0), 1.0 / weight.shape[0])
    pick = jax.random.choice(key, weight.shape[0], (size,), p=p)
    return {name: demos[name][pick] for name in ("obs", "action", "weight")}


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StudentState(PPOState):
    demos: dict  # :func:`demonstration_buffer`: obs, action, weight of the teacher's escapes
    teacher_state: object  # the teacher's memory along each environment's episode (leaves (num_envs, ...))


@dataclass(frozen=True)
class Student(PPO):
    config: StudentConfig = StudentConfig()
    env: MudPitEnv = dataclasses.field(default_factory=MudPitEnv, compare=False)
    name: str = "student"

    def init(self, key: jax.Array, env_params: EnvParams) -> StudentState:
        k_init, k_bc = jax.random.split(key)
        ts = super().init(k_init, env_params)
        demos = self.demonstrations(env_params)
        params = self._pretrain(ts.params, demos, k_bc)
        return StudentState(
            params=params,
            opt=self._optimiser().init(params),
            loop=ts.loop,
            key=ts.key,
            demos=demonstration_buffer(demos, self.config.bc_buffer_size, jax.random.fold_in(k_bc, 1)),
            teacher_state=self.fresh_teacher_states(),
        )

    @property
    def teacher(self):
        return TEACHERS[self.config.teacher]()

    def fresh_teacher_states(self) -> object:
        """The teacher's memory at an episode's start, one per environment of the rollout."""
        n = self.config.num_envs
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *x.shape)), self.teacher.init(teacher_key()))

    def cloning_weight(self, env_steps: jax.Array) -> jax.Array:
        """bc_coef * 2^(-steps / half-life): the cloning term's weight after ``env_steps`` steps."""
        c = self.config
        return c.bc_coef * 0.5 ** (env_steps / c.bc_half_life_steps)

    def _rollout(self, ts: StudentState, env_params: EnvParams, key: jax.Array):
        """PPO's rollout, with the teacher shadowing every environment: at each state the student visits
        it is asked what it would do, its memory following the student's path (and starting afresh at
        each episode's start); beside the trajectory go those labels and, for the cloning term on the
        escapes, a draw from the demonstration buffer per sample."""
        c, teacher, fresh = self.config, self.teacher, self.fresh_teacher_states()
        ask = jax.vmap(teacher.act, in_axes=(None, 0, 0, None, 0, None))

        def one_step(carry, k):
            loop, memory = carry
            label, memory = ask((), memory, loop.obs, teacher_key(), loop.env_state, env_params)
            loop, transition, log_prob, record = self._act_and_step(ts.params, loop, k, env_params)
            ended = lambda x: transition.done.reshape((-1,) + (1,) * (x.ndim - 1))  # noqa: E731
            memory = jax.tree.map(lambda f, m: jnp.where(ended(m), f, m), fresh, memory)
            return (loop, memory), (transition, log_prob, record, label)

        keys = jax.random.split(key, c.rollout_steps)
        (loop, memory), (traj, log_prob, records, labels) = jax.lax.scan(
            one_step, (ts.loop, ts.teacher_state), keys
        )
        shape = (c.rollout_steps, c.num_envs)
        pick = jax.random.randint(jax.random.fold_in(key, 1), shape, 0, ts.demos["obs"].shape[0])
        beside = {
            "teacher_action": labels,
            "demo_obs": ts.demos["obs"][pick],
            "demo_action": ts.demos["action"][pick],
            "demo_weight": ts.demos["weight"][pick],
            "cloning_weight": jnp.full(shape, self.cloning_weight(ts.loop.env_steps)),
        }
        rolled = dataclasses.replace(ts, loop=loop, teacher_state=memory)
        return rolled, traj, log_prob, records, beside

    def _loss(self, params, mb: dict):
        """PPO's loss plus the decaying cloning term on the escapes (DAPG) or on the visited states
        (DAgger); both cloning losses are logged."""
        total, scalars = super()._loss(params, mb)
        demo_mean, _ = self.actor.apply(params["actor"], mb["demo_obs"])
        escapes = behaviour_cloning_loss(demo_mean, mb["demo_action"], mb["demo_weight"])
        mean, _ = self.actor.apply(params["actor"], mb["obs"])
        visited = behaviour_cloning_loss(mean, mb["teacher_action"], jnp.ones(mean.shape[0]))
        cloning = escapes if self.config.bc_states == "escapes" else visited
        scalars = {**scalars, "cloning_escapes": escapes, "cloning_visited": visited}
        return total + mb["cloning_weight"][0] * cloning, scalars

    @functools.partial(jax.jit, static_argnums=0)
    def demonstrations(self, env_params: EnvParams) -> dict:
        """The teacher's episodes as flat samples: ``obs``, ``action``, ``return`` and ``weight`` (1 on
        the steps of an escaped episode, 0 elsewhere), every step of every pit's episode."""
        ep = teacher_episodes(env_params, self.teacher)
        weight = ep["alive"] & ep["escaped"][:, None]
        flat = lambda x: x.reshape((-1, *x.shape[2:]))  # noqa: E731
        returns = discounted_returns(ep["reward"], ep["alive"], self.config.gamma)
        return {
            "obs": flat(ep["obs"]),
            "action": flat(ep["action"]),
            "return": flat(returns),
            "weight": flat(weight).astype(jnp.float32),
        }

    def _pretrain_loss(self, params, mb: dict):
        mean, _ = self.actor.apply(params["actor"], mb["obs"])
        bc = behaviour_cloning_loss(mean, mb["action"], mb["weight"])
        value = weighted_mean((mb["return"] - self._value(params, mb["obs"])) ** 2, mb["weight"])
        return bc + self.config.vf_coef * value, jnp.stack([bc, value])

    @functools.partial(jax.jit, static_argnums=0)
    def _pretrain(self, params: dict, demos: dict, key: jax.Array) -> dict:
        """Behaviour cloning and the critic's fit on the teacher's escapes (module docstring)."""
        c = self.config
        n = demos["obs"].shape[0]
        n_mb = max(1, n // c.bc_minibatch_size)
        tx = optax.adam(c.bc_learning_rate)

        def grad_step(carry, mb):
            params, opt = carry
            grads, _ = jax.grad(self._pretrain_loss, has_aux=True)(params, mb)
            updates, opt = tx.update(grads, opt, params)
            return (optax.apply_updates(params, updates), opt), None

        def epoch(carry, k):
            perm = jax.random.permutation(k, n)[: n_mb * c.bc_minibatch_size]
            mbs = jax.tree.map(lambda x: x[perm].reshape((n_mb, -1, *x.shape[1:])), demos)
            return jax.lax.scan(grad_step, carry, mbs)[0], None

        (params, _), _ = jax.lax.scan(epoch, (params, tx.init(params)), jax.random.split(key, c.bc_epochs))
        return params
