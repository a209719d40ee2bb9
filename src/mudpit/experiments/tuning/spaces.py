"""What a study may tune, per algorithm: only what the paper does not print, each range with its reason.

Tables 5 (TAMPO) and A1-A3 (SAC, PPO, DDPG) print learning rates, discounts, GAE's lambda, PPO's
epochs, minibatch size, clip and entropy coefficient, SAC's and DDPG's buffer, batch and tau, SAC's
temperature and DDPG's noise: those stay as printed. A space holds the rest: the rollout's shape, the
update schedule where it is not printed, the update-to-data ratio and learning starts of the replay
learners, gradient clipping, the actor's initial sigma and the critic's lambda-return.

One exception, said plainly: **TAMPO's temperature has no unit in the paper.** Eq. (35)'s alpha_0 = 0.2
and alpha_min = 0.01 weigh an entropy against advantages whose scale the paper never gives (its
returns are several hundred per episode, ours -40 to +50 in base units). So TAMPO's space holds whether
advantages are normalised and ``alpha_scale``, one multiplier on alpha_0 and alpha_min together; the
shape of Eq. (35), its lambdas and beta_H stay as printed.

Every space contains the as-printed setting (:func:`as_printed_params`), which each study runs as its
first trial, so the study's table puts the tuned and the as-printed settings on the same pits and seeds.

A user may replace a space with a JSON file (``mudpit tune --space FILE``) in the form
:func:`space_to_json` writes: ``{"name": {"low": x, "high": y, "log": bool, "int": bool}}`` for a range,
``{"name": {"choices": [...]}}`` for a set; names are fields of the algorithm's config (or
``alpha_scale`` for TAMPO). :func:`read_space` checks it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

from mudpit.agents.registry import default_config

#: TAMPO's one derived parameter: a multiplier on Eq. (35)'s alpha_0 and alpha_min (module docstring).
ALPHA_SCALE = "alpha_scale"


@dataclass(frozen=True)
class Param:
    """One dimension of a space: a range (``low``..``high``, log-uniform when ``log``, integers when
    ``integer``) or a set of ``choices``; ``reason`` says why it is tuned and why this range."""

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple | None = None
    reason: str = ""

    def __post_init__(self):
        if self.choices is not None:
            if self.low is not None or self.high is not None or not self.choices:
                raise ValueError(
                    f"search space {self.name}: give a non-empty choices list or a low/high range"
                )
            if len(set(self.choices)) != len(self.choices):
                raise ValueError(f"search space {self.name}: its choices repeat a value")
            return
        if self.low is None or self.high is None:
            raise ValueError(f"search space {self.name}: give low and high, or choices")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(
                f"search space {self.name}: low {self.low} must be finite and below high {self.high}"
            )
        if self.log and self.low <= 0:
            raise ValueError(f"search space {self.name}: a log range needs low > 0, got {self.low}")
        if self.integer and (self.low != int(self.low) or self.high != int(self.high)):
            raise ValueError(f"search space {self.name}: an integer range needs integer bounds")

    def suggest(self, trial):
        if self.choices is not None:
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.name, self.low, self.high, log=self.log)

    def contains(self, value) -> bool:
        if self.choices is not None:
            return value in self.choices
        return self.low <= value <= self.high


_ROLLOUT = (
    Param(
        "num_envs",
        choices=(64, 128, 256),
        reason="the rollout's width: unprinted; half to twice ours, powers of two so that minibatches divide",
    ),
    Param(
        "rollout_steps",
        choices=(32, 64, 128),
        reason="the rollout's length (3.2-12.8 s of a 25.6-s episode): unprinted, half to twice ours",
    ),
)
_ON_POLICY_COMMON = (
    *_ROLLOUT,
    Param(
        "max_grad_norm",
        low=0.1,
        high=10.0,
        log=True,
        reason="gradient clipping is unprinted; SB3's 0.5 sits inside two decades of it",
    ),
    Param(
        "sigma_init",
        low=0.1,
        high=0.9,
        reason="the actor's initial sigma (action half ranges) is unprinted; from near-greedy to near "
        "sigma_max (1), strictly inside the actor's bounds",
    ),
)
_OFF_POLICY_COMMON = (
    Param(
        "num_envs",
        choices=(16, 32, 64),
        reason="environments per iteration: unprinted; half to twice ours",
    ),
    Param(
        "rollout_steps",
        choices=(8, 16, 32),
        reason="steps per environment between updates: unprinted; half to twice ours",
    ),
    Param(
        "update_to_data",
        choices=(1 / 128, 1 / 64, 1 / 32, 1 / 16, 1 / 8),
        reason="gradient updates per transition: unprinted; powers of two so that every rollout shape "
        "gives whole updates (the smallest, 16 x 8, one), from half SAC's to 4x DDPG's",
    ),
    Param(
        "learning_starts",
        low=1000,
        high=50000,
        log=True,
        integer=True,
        reason="uniform-random transitions before the first update: unprinted; 1k to 50k (about 4 to 200 "
        "full episodes)",
    ),
)

#: The search space of each algorithm (the module docstring says what is in and what stays printed).
SPACES: dict[str, tuple[Param, ...]] = {
    "tampo": (
        *_ON_POLICY_COMMON,
        Param(
            "epochs",
            low=1,
            high=10,
            integer=True,
            reason="passes over a rollout: unprinted for TAMPO; ours 2, PPO's 10",
        ),
        Param(
            "minibatches",
            choices=(4, 8, 16, 32, 64, 128),
            reason="minibatches per pass: unprinted for TAMPO; ours 8, PPO's 64-sample minibatches give 128",
        ),
        Param(
            "normalize_advantages",
            choices=(False, True),
            reason="the paper gives no unit to alpha against the advantages (module docstring)",
        ),
        Param(
            ALPHA_SCALE,
            low=0.01,
            high=2.0,
            log=True,
            reason="one multiplier on alpha_0 and alpha_min, Eq. (35) unitless in the paper (module "
            "docstring); 0.05 puts alpha_0 at PPO's 0.01, 2 doubles it",
        ),
        Param(
            "critic_lambda",
            low=0.0,
            high=1.0,
            reason="the critic's lambda-return is unprinted; 0 is Eq. (37)'s one-step target exactly",
        ),
    ),
    "ppo": _ON_POLICY_COMMON,
    "sac": (
        *_OFF_POLICY_COMMON,
        Param("alpha_lr", low=1e-4, high=1e-2, log=True, reason="the temperature's Adam rate is unprinted"),
    ),
    "ddpg": _OFF_POLICY_COMMON,
    # ours (docs/beyond.md): PPO's unprinted choices, and how long the start from the teacher lasts
    "student": (
        *_ON_POLICY_COMMON,
        Param(
            "bc_epochs",
            choices=(0, 5, 20, 60),
            reason="passes of the fit to the teacher's escapes: none (plain PPO) to three times ours",
        ),
        Param(
            "bc_coef",
            choices=(0.0, 0.3, 1.0, 3.0),
            reason="the cloning term kept in PPO's loss: none (a start alone) to 10x the surrogate's size",
        ),
    ),
}


def space_of(algorithm: str) -> tuple[Param, ...]:
    if algorithm not in SPACES:
        raise ValueError(f"no search space for {algorithm!r}; spaces exist for {', '.join(SPACES)}")
    return SPACES[algorithm]


def config_overrides(algorithm: str, variant: str, params: dict) -> dict:
    """A trial's sampled ``params`` as overrides of the algorithm's config (TAMPO's ``alpha_scale``
    becomes alpha_0 and alpha_min, the variant's own values scaled)."""
    overrides = dict(params)
    scale = overrides.pop(ALPHA_SCALE, None)
    if scale is not None:
        base = default_config(algorithm, variant)
        overrides["alpha_0"], overrides["alpha_min"] = base.alpha_0 * scale, base.alpha_min * scale
    return overrides


def as_printed_params(algorithm: str, variant: str, space, fixed: dict) -> dict:
    """The space's coordinates of the default config with the study's fixed ``--set`` overrides:
    the as-printed trial. Refused if a space leaves it out (a user's ``--space`` can)."""
    config = dataclasses.replace(default_config(algorithm, variant), **fixed)
    params = {}
    for p in space:
        value = 1.0 if p.name == ALPHA_SCALE else getattr(config, p.name)
        if not p.contains(value):
            raise ValueError(
                f"search space {p.name} must contain the as-printed value {value!r}, which every study runs "
                "as its first trial"
            )
        params[p.name] = value
    return params


def space_to_json(space) -> dict:
    out = {}
    for p in space:
        if p.choices is not None:
            out[p.name] = {"choices": list(p.choices), "reason": p.reason}
        else:
            out[p.name] = {"low": p.low, "high": p.high, "log": p.log, "int": p.integer, "reason": p.reason}
    return out


def read_space(path, algorithm: str, variant: str, fixed: dict) -> tuple[Param, ...]:
    """A space from a JSON file (module docstring), every name and range checked."""
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"search space {path} is not valid JSON ({err})") from None
    if not isinstance(data, dict) or not data:
        raise ValueError(f'search space {path} must be a JSON object of parameters, e.g. {{"epochs": ...}}')
    return space_from_json(data, algorithm, variant, fixed, str(path))


def fixed_by(name: str, fixed) -> bool:
    """Whether the overrides ``fixed`` (field names) settle the space's parameter ``name``: the field
    itself, or for TAMPO's ``alpha_scale`` either of the two temperatures it scales."""
    return name in fixed or (name == ALPHA_SCALE and bool({"alpha_0", "alpha_min"} & set(fixed)))


def space_from_json(data: dict, algorithm: str, variant: str, fixed: dict, where: str = "--space"):
    valid = {f.name for f in dataclasses.fields(default_config(algorithm, variant))}
    valid |= {ALPHA_SCALE} if algorithm == "tampo" else set()
    space = []
    for name, spec in data.items():
        if name not in valid:
            raise ValueError(
                f"{where}: {name!r} is not a field of {algorithm}'s config; valid: {', '.join(sorted(valid))}"
            )
        if fixed_by(name, fixed):
            raise ValueError(f"{where}: {name} is both fixed by --set and searched; give it in one place")
        keys = {"choices", "low", "high", "log", "int", "reason"}
        if not isinstance(spec, dict) or set(spec) - keys:
            raise ValueError(f"{where}: {name} takes an object with choices, or low, high, log and int")
        try:
            choices = tuple(spec["choices"]) if "choices" in spec else None
            space.append(
                Param(
                    name,
                    low=None if choices is not None else float(spec["low"]),
                    high=None if choices is not None else float(spec["high"]),
                    log=bool(spec.get("log", False)),
                    integer=bool(spec.get("int", False)),
                    choices=choices,
                    reason=str(spec.get("reason", "given by the user")),
                )
            )
        except (KeyError, TypeError) as err:
            raise ValueError(f"{where}: {name} needs low and high, or choices ({err})") from None
    as_printed_params(algorithm, variant, space, fixed)
    return tuple(space)
