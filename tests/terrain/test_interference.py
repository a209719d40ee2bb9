import itertools

import numpy as np
import pytest

from mudpit.terrain.interference import (
    ARTICULATION_GROUND_CLEARANCE_M,
    geometric_d_max,
    min_joint_clearance,
    printed_formula_d_max,
)


def test_flat_ground_clearance_is_the_joint_clearance():
    assert min_joint_clearance(1e-6, 3.0) == pytest.approx(ARTICULATION_GROUND_CLEARANCE_M, abs=2e-3)


def test_clearance_shrinks_with_depth_and_vanishes_at_d_max():
    depths = [0.2, 0.5, 0.8, 1.1]
    c = [min_joint_clearance(d, 3.0) for d in depths]
    assert all(a > b for a, b in itertools.pairwise(c))
    d_max = geometric_d_max(3.0)
    assert min_joint_clearance(d_max, 3.0) == pytest.approx(0.0, abs=5e-3)
    assert min_joint_clearance(d_max + 0.05, 3.0) < 0.0


def test_wider_pits_allow_deeper_pits_beyond_the_wheelbase():
    """Once the pit is wider than the machine is long, a wider rim is a gentler crest."""
    b = [2.0, 3.0, 4.0, 5.0]
    d = [geometric_d_max(x) for x in b]
    assert all(x < y for x, y in itertools.pairwise(d))
    # same trend and order of magnitude as the printed (garbled) Eq. (5)
    ratio = np.array(d) / printed_formula_d_max(b)
    assert np.all((ratio > 0.8) & (ratio < 1.6))


def test_many_pits_are_checked_at_once_as_each_alone():
    """Issue 36, 5: a 10,000-row CSV took minutes at one bisection per row; the vectorised check gives
    each pit's own clearance, block by block."""
    from mudpit.terrain import interference

    depth = np.array([0.2, 1.5, 0.9, 1.4, 0.05, 2.0])
    b_m = np.array([1.0, 1.0, 3.0, 3.0, 5.0, 5.0])
    one_by_one = [min_joint_clearance(d, b) for d, b in zip(depth, b_m, strict=True)]
    blocks = []
    at_once = interference.joint_clearances(depth, b_m, on_block=lambda done, total: blocks.append(done))
    np.testing.assert_allclose(at_once, one_by_one, rtol=0, atol=1e-12)
    assert blocks == [len(depth)]
    flags = interference.interferes(depth, b_m)
    assert flags.tolist() == [d > geometric_d_max(b) for d, b in zip(depth, b_m, strict=True)]
    assert flags.any() and not flags.all()
