"""The validation pits: a fixed part of the training set that tuning scores on and never trains on.

A study must never see a test set (interp, extrap), and a trial scored on the pits it trained on would
reward memorising them. So the training set's 768 pits (8 mu_base x 8 b_m x 12 depths, Section 4.1) are
cut by one stated rule into 96 validation pits and 672 fitting pits:

    a pit is a validation pit  <=>  (i_mu + i_b + i_d) mod 8 == 0,

with i_mu, i_b, i_d its indices on the training grids of mu_base, b_m and depth. The rule is a Latin
stripe: every mu_base value, every b_m value and every depth appears among the validation pits in
equal numbers (12, 12 and 8), every (mu_base, b_m) cell holds one or two of them, so the validation set
spans the training distribution as evenly as a grid allows, and no random draw has to be recorded.
The final trainings use the whole training set, as the paper does.
"""

from __future__ import annotations

from mudpit.terrain.scenarios import INTERP_BM, S_BM, S_D, S_MU, scenario_set

#: The stripe's period: one pit in eight of the training set is a validation pit (96 of 768).
VALIDATION_PERIOD = 8
#: The b_m values of the training set (the interpolation set holds b_m = 3.0).
TRAINING_BM = tuple(b for b in S_BM if b != INTERP_BM)


def is_validation_pit(scenario) -> bool:
    """The module docstring's rule, for a pit of the training set."""
    i_mu, i_b, i_d = S_MU.index(scenario.mu_base), TRAINING_BM.index(scenario.b_m), S_D.index(scenario.depth)
    return (i_mu + i_b + i_d) % VALIDATION_PERIOD == 0


def split_training_set() -> tuple[tuple, tuple]:
    """(fitting pits, validation pits) of the training set, each in the training set's order."""
    train = scenario_set("train")
    validation = tuple(s for s in train if is_validation_pit(s))
    fitting = tuple(s for s in train if not is_validation_pit(s))
    return fitting, validation
