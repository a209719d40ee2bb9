"""The learning algorithms and TAMPO's ablations by name, as rejax's ``get_algo`` names its own.

``mudpit train --algo/--variant``, the reproduce plan, evaluation (rebuilding a run's algorithm from its
description) and the report's rows all read the names here. The algorithm modules are imported on use,
so naming an algorithm loads only that one.
"""

from __future__ import annotations

import dataclasses
import importlib

from mudpit.options import ALGORITHMS, TAMPO_VARIANTS

#: The paper's comparison in the order its tables print it (Section 4.2), with the names they print.
PAPER_ALGORITHMS = {"tampo": "TAMPO", "sac": "SAC", "ppo": "PPO", "ddpg": "DDPG"}


#: Fields a config gained after runs had been stored without them, with the value those runs trained with:
#: a stored run description that lacks one is read with that value, not with today's default.
PREDATED_DEFAULTS = {"tampo": {"gae_next_value": "target"}}


def stored_config(name: str, config: dict) -> dict:
    """A stored run's config (a dict) with the fields it predates at the values it was trained with."""
    return {**PREDATED_DEFAULTS.get(name, {}), **config}


def variants() -> tuple[str, ...]:
    """TAMPO's variants: ``full`` and the ablations of Section 4.4."""
    return tuple(TAMPO_VARIANTS)


def ablations() -> tuple[str, ...]:
    return tuple(v for v in TAMPO_VARIANTS if v != "full")


def paper_rows() -> list[tuple[str, str]]:
    """(algorithm, variant) of the paper's four algorithms, then TAMPO's ablations."""
    return [(a, "full") for a in PAPER_ALGORITHMS] + [("tampo", v) for v in ablations()]


def label_of(algorithm: str, variant: str) -> str:
    """The name a table prints for a run: the paper's, with the ablation after it."""
    paper = PAPER_ALGORITHMS.get(algorithm, algorithm.upper())
    return paper if variant == "full" else f"{paper} {variant}"


def check_choice(name: str, variant: str = "full") -> None:
    """Refuse (``ValueError``) an unknown algorithm, or a variant the algorithm does not have."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(ALGORITHMS)}")
    if name == "tampo" and variant not in TAMPO_VARIANTS:
        raise ValueError(
            f"variant {variant!r} is not one of tampo's; valid variants: {', '.join(TAMPO_VARIANTS)}"
        )
    if name != "tampo" and variant != "full":
        raise ValueError(
            f"variant {variant!r} is not one of {name}'s: it is a TAMPO ablation; {name} has only 'full'"
        )


def default_config(name: str, variant: str = "full"):
    """The config ``mudpit train --algo name --variant variant`` trains with when nothing is ``--set``."""
    check_choice(name, variant)
    module_name, _, config_name = ALGORITHMS[name]
    module = importlib.import_module(module_name)
    if name == "tampo":
        return module.variant_config(variant)
    return getattr(module, config_name)()


def make_algorithm(name: str, env, variant: str = "full", **config_overrides):
    """The algorithm ``name`` on ``env`` with its default config (TAMPO: the ``variant``'s), overridden
    by ``config_overrides``. Unknown names, variants and config keys raise ``ValueError``."""
    config = default_config(name, variant)
    module_name, cls_name, config_name = ALGORITHMS[name]
    valid = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(config_overrides) - valid)
    if unknown:
        raise ValueError(f"unknown {config_name} keys {unknown}; valid keys: {', '.join(sorted(valid))}")
    cls = getattr(importlib.import_module(module_name), cls_name)
    return cls(config=dataclasses.replace(config, **config_overrides), env=env)
