"""One small bank for the agents' tests: two hard Tables 7-8 cells with a short episode, built once."""

import pytest

from mudpit.env.config import EnvConfig
from mudpit.env.functional import make_params
from mudpit.terrain.scenarios import get_scenario

#: Cells no controller of the literature world escapes in 10 s: low adhesion on a b_m 3.3 m wall,
#: and a narrow 0.6 m pit at mid adhesion.
HARD_CELLS = ("extrap-mu0.37-b3.3-d0.42", "extrap-mu0.52-b1.8-d0.60")


@pytest.fixture(scope="session")
def hard_params():
    return make_params([get_scenario(i) for i in HARD_CELLS], EnvConfig(t_max=80), heading_samples=1)
