"""``mudpit train --preset``: a study's best trial applied as --set items, refused where it would
silently replace a value or does not fit the algorithm."""

import json

import pytest

from mudpit.cli import main
from mudpit.experiments.training.presets import apply_preset, preset_record, read_preset, shipped_presets


def _write(tmp_path, record) -> str:
    path = tmp_path / "preset.json"
    path.write_text(json.dumps(record))
    return str(path)


def test_a_preset_file_applies_beneath_the_set_items(tmp_path):
    record = preset_record(
        "tampo", {"epochs": 4, "normalize_advantages": True}, {"t_max": 128}, study="s", trial=3
    )
    preset = read_preset(_write(tmp_path, record), "tampo")
    algo, env = apply_preset(preset, {"actor_lr": 1e-4}, {})
    assert algo == {"epochs": 4, "normalize_advantages": True, "actor_lr": 1e-4} and env == {"t_max": 128}
    with pytest.raises(ValueError, match="--set epochs: also set by the preset"):
        apply_preset(preset, {"epochs": 10}, {})


@pytest.mark.parametrize(
    ("record", "words"),
    [
        (preset_record("sac", {}, {}), "a preset for 'sac', not for tampo"),
        ({"algorithm": "tampo", "overrides": {}}, "not a preset of format 1"),
        ({**preset_record("tampo", {}, {}), "overrides": [1]}, "overrides must be an object"),
    ],
)
def test_a_preset_that_does_not_fit_is_refused(tmp_path, record, words):
    with pytest.raises(ValueError, match=words):
        read_preset(_write(tmp_path, record), "tampo")


def test_the_student_takes_ppos_presets_and_no_others(tmp_path):
    """The student is PPO with a start: PPO's tuned preset is one of its settings."""
    assert read_preset("tuned", "student") == read_preset("tuned", "ppo")
    with pytest.raises(ValueError, match="a preset for 'sac', not for student"):
        read_preset(_write(tmp_path, preset_record("sac", {}, {})), "student")


def test_an_unknown_preset_name_says_where_tuned_presets_come_from(tmp_path, capsys):
    code = main(
        ["train", "--algo", "tampo", "--preset", "nosuch", "--episodes", "1", "--out", str(tmp_path / "r")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "docs/tuning.md" in err and "shipped: tuned" in err


SHIPPED = [(a, name) for a in ("tampo", "ppo", "sac", "ddpg") for name in shipped_presets(a)]


@pytest.mark.parametrize(("algorithm", "name"), SHIPPED)
def test_every_shipped_preset_is_a_config_its_algorithm_accepts(algorithm, name):
    """A shipped preset is a study's best trial of that algorithm: its fields build the algorithm's
    config (the cross-field checks included) and the environment's, with the study it came from."""
    import dataclasses

    from mudpit.agents.registry import default_config
    from mudpit.env.config import EnvConfig

    preset = read_preset(name, algorithm)
    config = dataclasses.replace(default_config(algorithm), **preset["overrides"])
    assert {k: getattr(config, k) for k in preset["overrides"]} == preset["overrides"]
    EnvConfig(**preset["env_overrides"])
    assert preset["study"] == f"{algorithm}-full" and preset["trial"] >= 0 and len(preset["commit"]) == 40


def test_a_preset_with_an_unknown_field_is_refused_by_the_config(tmp_path, capsys):
    path = _write(tmp_path, preset_record("tampo", {"bogus": 1}, {}))
    code = main(
        ["train", "--algo", "tampo", "--preset", path, "--episodes", "1", "--out", str(tmp_path / "r")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "bogus" in err and len(err.splitlines()) == 1
