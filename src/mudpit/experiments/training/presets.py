"""``mudpit train --preset NAME|FILE``: config overrides kept under a name, such as a study's best trial.

A preset is a JSON object: ``algorithm``, ``overrides`` (algorithm config fields and their values),
``env_overrides`` (EnvConfig fields), and where it came from (``study``, ``trial``,
``validation_score``, ``commit``). ``NAME`` is looked up as ``mudpit/data/presets/ALGORITHM-NAME.json``
(shipped with the package), or as the preset of the algorithm it is built on
(:data:`mudpit.options.PRESET_BASES`: the student takes PPO's); anything that names a file is read as
one. The items apply as ``--set`` items would; a key given both by the preset and by ``--set`` is
refused, so no value is silently replaced.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from mudpit.options import PRESET_BASES

PRESET_FORMAT = 1


def preset_record(algorithm: str, overrides: dict, env_overrides: dict, **source) -> dict:
    """A preset as :func:`read_preset` reads it (``source``: study, trial, validation_score, commit)."""
    return {
        "format": PRESET_FORMAT,
        "algorithm": algorithm,
        "overrides": overrides,
        "env_overrides": env_overrides,
        **source,
    }


def shipped_presets(algorithm: str) -> list[str]:
    folder = resources.files("mudpit") / "data" / "presets"
    prefix = f"{algorithm}-"
    return sorted(
        p.name[len(prefix) : -5]
        for p in folder.iterdir()
        if p.name.startswith(prefix) and p.name.endswith(".json")
    )


def read_preset(name: str, algorithm: str) -> dict:
    """The preset ``name`` (shipped) or the file ``name``, checked to be one for ``algorithm``."""
    path = Path(name)
    takes = (algorithm, *([PRESET_BASES[algorithm]] if algorithm in PRESET_BASES else []))
    if not path.is_file():
        folder = resources.files("mudpit") / "data" / "presets"
        shipped = next(
            (folder / f"{a}-{name}.json" for a in takes if (folder / f"{a}-{name}.json").is_file()), None
        )
        if shipped is None:
            known = ", ".join(sorted({n for a in takes for n in shipped_presets(a)})) or "none yet"
            raise ValueError(
                f"--preset {name}: no such file, nor a preset of {algorithm} so named (shipped: {known}); "
                "the tuned presets come from the studies of docs/tuning.md, and `mudpit tune ... --summary` "
                "writes a study's best trial as DIR/preset.json"
            )
        path = Path(str(shipped))
    try:
        preset = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"--preset {path} is not valid JSON ({err})") from None
    if not isinstance(preset, dict) or preset.get("format") != PRESET_FORMAT:
        raise ValueError(
            f"--preset {path} is not a preset of format {PRESET_FORMAT} (see mudpit/data/presets)"
        )
    if preset.get("algorithm") not in takes:
        raise ValueError(f"--preset {path} is a preset for {preset.get('algorithm')!r}, not for {algorithm}")
    for key in ("overrides", "env_overrides"):
        if not isinstance(preset.get(key, {}), dict):
            raise ValueError(f"--preset {path}: {key} must be an object of config fields and values")
    return preset


def apply_preset(preset: dict, algo_overrides: dict, env_overrides: dict) -> tuple[dict, dict]:
    """The ``--set`` overrides with the preset's beneath them; a key in both is refused."""
    both = sorted(set(preset.get("overrides", {})) & set(algo_overrides))
    both += sorted(set(preset.get("env_overrides", {})) & set(env_overrides))
    if both:
        raise ValueError(f"--set {', '.join(both)}: also set by the preset; give each key in one place")
    return {**preset.get("overrides", {}), **algo_overrides}, {
        **preset.get("env_overrides", {}),
        **env_overrides,
    }
