"""``mudpit train --set KEY=VALUE``: overrides of the algorithm config or the EnvConfig, parsed to their
declared types, and the overrides a stored run description restates."""

from __future__ import annotations

import dataclasses
import math
import types
import typing

from mudpit.agents.registry import default_config, stored_config
from mudpit.env.config import EnvConfig

#: The prefixes that say which config a ``--set`` key belongs to when a name is in both.
OVERRIDE_SCOPES = ("algo", "env")


# ---- --set KEY=VALUE --------------------------------------------------------------------------------------


def _settable_fields(algorithm: str, variant: str) -> dict[str, tuple[type, dict[str, object]]]:
    """{scope: (config class, {field: declared type})} of the two configs ``--set`` reaches."""
    algo_cls = type(default_config(algorithm, variant))
    return {
        scope: (cls, typing.get_type_hints(cls))
        for scope, cls in zip(OVERRIDE_SCOPES, (algo_cls, EnvConfig), strict=True)
    }


def parse_overrides(items, algorithm: str, variant: str = "full") -> tuple[dict, dict]:
    """``mudpit train --set KEY=VALUE`` items as (algorithm config overrides, EnvConfig overrides).

    KEY is a field of the algorithm's config dataclass or of :class:`~mudpit.env.config.EnvConfig`
    (``algo.KEY`` / ``env.KEY`` say which when a name is a field of both); VALUE is parsed to the type
    the field declares: ``int``, ``float`` (finite), ``bool`` (true/false), ``str``, and ``None`` where
    the field allows it. Ranges and choices are the dataclasses' own checks, run when the configs are
    built. An unknown, ambiguous, repeated or malformed item raises ``ValueError``."""
    scopes = _settable_fields(algorithm, variant)
    parsed: dict[str, dict] = {scope: {} for scope in scopes}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set takes KEY=VALUE (e.g. --set actor_lr=1e-4), got {item!r}")
        prefix, dot, name = key.rpartition(".")
        if dot and prefix not in scopes:
            raise ValueError(
                f"--set {key}: a prefix must be one of {', '.join(OVERRIDE_SCOPES)}, not {prefix!r}"
            )
        owners = [prefix] if dot else [scope for scope, (_, hints) in scopes.items() if name in hints]
        if not owners or name not in scopes[owners[0]][1]:
            valid = "; ".join(f"{cls.__name__}: {', '.join(hints)}" for cls, hints in scopes.values())
            raise ValueError(f"unknown --set key {key!r}; valid keys are the fields of {valid}")
        if len(owners) > 1:
            raise ValueError(
                f"--set {key}: {name} is a field of both "
                f"{' and '.join(scopes[o][0].__name__ for o in owners)}; write algo.{name} or env.{name}"
            )
        (scope,) = owners
        if name in parsed[scope]:
            raise ValueError(f"--set {key} is given twice; give each key once")
        cls, hints = scopes[scope]
        parsed[scope][name] = _parse_value(text.strip(), hints[name], f"--set {key}: {cls.__name__}.{name}")
    return parsed["algo"], parsed["env"]


def _parse_value(text: str, declared, what: str):
    """``text`` as a value of the ``declared`` type (a type, or a union with None)."""
    union = typing.get_origin(declared) in (typing.Union, types.UnionType)
    if union and text.lower() == "none":  # every union a config declares is "T | None"
        return None
    (kind,) = [t for t in typing.get_args(declared) if t is not type(None)] if union else [declared]
    optional = " or None" if union else ""
    if kind is bool:
        words = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}
        if text.lower() not in words:
            raise ValueError(f"{what} takes true or false{optional}, got {text!r}")
        return words[text.lower()]
    if kind is int:
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"{what} takes an integer{optional}, got {text!r}") from None
    if kind is float:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{what} takes a number{optional}, got {text!r}") from None
        if not math.isfinite(value):
            raise ValueError(f"{what} takes a finite number{optional}, got {text!r}")
        return value
    return text  # a str field: its choices are the dataclass's own check


def config_overrides(algorithm: str, variant: str, config: dict, env: dict) -> dict[str, object]:
    """The ``--set`` items (key as ``--set`` takes it: value) that turn ``mudpit train``'s defaults for
    ``algorithm``/``variant`` into the algorithm config ``config`` and the env config ``env`` (dicts, as
    a run description stores them). A field a stored config predates counts at the value such runs
    trained with (:data:`~mudpit.agents.registry.PREDATED_DEFAULTS`), else at its default."""
    scopes = _settable_fields(algorithm, variant)
    config = stored_config(algorithm, config)
    defaults = {"algo": dataclasses.asdict(default_config(algorithm, variant)), "env": EnvConfig().to_dict()}
    overrides = {}
    for scope, values in (("algo", config), ("env", env)):
        for name, value in values.items():
            if name in defaults[scope] and value != defaults[scope][name]:
                in_both = all(name in hints for _, hints in scopes.values())
                overrides[f"{scope}.{name}" if in_both else name] = value
    return overrides
