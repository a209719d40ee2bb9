"""checkpoint.json is sealed by its own hash: a count edited by hand is refused, not trusted."""

import json

import numpy as np
import pytest

from mudpit.experiments.store import checkpoint

IDENTITY = checkpoint.Identity("tampo", "full", "hash", "0.2.0")
PROGRESS = {"iterations": 4, "log_rows": 512, "episodes_per_seed": [256, 256], "env_steps_per_seed": 512}


@pytest.fixture
def saved(tmp_path):
    checkpoint.save(tmp_path, {"w": np.ones(3, np.float32)}, IDENTITY, PROGRESS)
    return tmp_path


def test_a_count_edited_in_checkpoint_json_is_refused(saved):
    meta = checkpoint.read_metadata(saved)
    assert meta["format"] == checkpoint.FORMAT_VERSION and meta["log_rows"] == 512
    for field, value in (("log_rows", 100), ("episodes_per_seed", [256, 100]), ("iterations", 3)):
        edited = {**meta, field: value}
        (saved / checkpoint.METADATA).write_text(json.dumps(edited, indent=2))
        with pytest.raises(checkpoint.CheckpointError, match="was altered after it was written"):
            checkpoint.read_metadata(saved)
        with pytest.raises(checkpoint.CheckpointError, match="was altered"):
            checkpoint.load(saved, {"w": np.zeros(3, np.float32)}, IDENTITY)


def test_a_resealed_edit_and_a_format_2_checkpoint_are_read(saved):
    meta = checkpoint.read_metadata(saved)
    checkpoint.write_metadata(saved, {**meta, "log_rows": 100})  # a deliberate edit, sealed again
    assert checkpoint.read_metadata(saved)["log_rows"] == 100
    # format 2 carried no hash: still read (its counts are cross-checked against the log by its readers)
    old = {k: v for k, v in meta.items() if k != checkpoint.METADATA_HASH} | {"format": 2}
    (saved / checkpoint.METADATA).write_text(json.dumps(old))
    assert checkpoint.read_metadata(saved)["log_rows"] == 512
