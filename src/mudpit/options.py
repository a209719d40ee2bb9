"""The named choices of mudpit's commands (scenario sets, algorithms, TAMPO's ablations, controllers,
start poses, cameras) and the bootstrap default, in a module that imports nothing.

The modules that act on these names import them from here, and ``mudpit --help`` or a mistyped
argument is answered from here, without loading JAX, the simulator or the scenario bank (seconds).
"""

#: The paper's scenario sets (Section 4.1), :func:`mudpit.terrain.scenarios.scenario_set`'s names.
SET_NAMES = ("train", "interp", "extrap")
#: Formats of ``mudpit scenarios list``.
TABLE_FORMATS = ("csv", "json")

#: Learning algorithm name -> (module, algorithm class, config class) under mudpit.agents, as strings
#: that :func:`mudpit.agents.registry.make_algorithm` imports on use.
ALGORITHMS = {
    "tampo": ("mudpit.agents.tampo", "TAMPO", "TAMPOConfig"),
    "ppo": ("mudpit.agents.ppo", "PPO", "PPOConfig"),
    "sac": ("mudpit.agents.sac", "SAC", "SACConfig"),
    "ddpg": ("mudpit.agents.ddpg", "DDPG", "DDPGConfig"),
    # ours, beyond the paper (docs/beyond.md): PPO started from the recovery heuristic's escapes
    "student": ("mudpit.agents.student", "Student", "StudentConfig"),
}

#: An algorithm built on another takes that one's presets (``mudpit train --preset``) where it has none of
#: its own: the student is PPO with a start, so PPO's tuned setting is a setting of the student's.
PRESET_BASES = {"student": "ppo"}

#: The ablations of Section 4.4 as TAMPOConfig overrides (``mudpit train --variant``).
TAMPO_VARIANTS: dict[str, dict] = {
    "full": {},
    "no-uncertainty": {"lambda_v": 0.0},
    "no-progress": {"lambda_eta": 0.0},
    "no-terrain": {"lambda_d": 0.0},
    # Not tuned per run: the mean of the context-free schedule alpha_0 e^(-beta_H t) over the paper's
    # 10,000 episodes, 0.2 (1 - e^-1) = 0.126, so the variant explores as much on average, only without
    # adapting to the context.
    "fixed-alpha": {"fixed_alpha": 0.126},
}

#: The controllers ``mudpit evaluate --policy`` compares the trained policies with.
REFERENCE_POLICIES = ("heuristic", "ceiling", "random")
#: The policies ``mudpit rollout --policy`` drives one episode with.
ROLLOUT_POLICIES = ("random", "heuristic")

#: Where the machine starts in its pit (see :mod:`mudpit.env.params`).
START_POSES = ("drum-over-centre", "cg-over-centre")

#: Cameras of ``mudpit view --video``.
CAMERAS = ("iso", "top", "side", "follow")

#: Bootstrap replications of every 95 % interval (:mod:`mudpit.experiments.evaluation.statistics`).
BOOTSTRAP_REPS = 2000
