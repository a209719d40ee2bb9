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


def test_an_unknown_preset_name_says_where_tuned_presets_come_from(tmp_path, capsys):
    assert "tuned" not in shipped_presets("tampo") or pytest.skip("a tuned preset ships")
    code = main(
        ["train", "--algo", "tampo", "--preset", "tuned", "--episodes", "1", "--out", str(tmp_path / "r")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "docs/tuning.md" in err and "none yet" in err


def test_a_preset_with_an_unknown_field_is_refused_by_the_config(tmp_path, capsys):
    path = _write(tmp_path, preset_record("tampo", {"bogus": 1}, {}))
    code = main(
        ["train", "--algo", "tampo", "--preset", path, "--episodes", "1", "--out", str(tmp_path / "r")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "bogus" in err and len(err.splitlines()) == 1
