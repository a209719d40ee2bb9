"""Loading a trained policy: what a damaged run directory answers."""

import numpy as np
import pytest

from mudpit.experiments.evaluation.trained import _seeds_from_log
from mudpit.experiments.store import checkpoint


@pytest.mark.parametrize("keep", [0.5, 0.0])
def test_a_truncated_episode_log_is_a_checkpoint_error_not_a_traceback(tmp_path, keep):
    """A run whose checkpoint predates stored descriptions reads its seeds from the episode log; a log
    cut short (half of it, or empty) is named as unreadable, like every other damaged file."""
    np.savez(tmp_path / "episodes.npz", seed=np.array([0, 0, 1, 1]))
    data = (tmp_path / "episodes.npz").read_bytes()
    (tmp_path / "episodes.npz").write_bytes(data[: int(keep * len(data))])
    with pytest.raises(checkpoint.CheckpointError, match=r"episode log of .* is unreadable"):
        _seeds_from_log(tmp_path, 2)


def test_an_intact_episode_log_gives_the_seeds_in_training_order(tmp_path):
    np.savez(tmp_path / "episodes.npz", seed=np.array([3, 1, 3, 1, 1]))
    assert _seeds_from_log(tmp_path, 2) == [3, 1]
