"""Agents layer (Section 3.2; docs/design.md §5): the policy interface and the reference controllers."""

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.policy import Policy, RandomPolicy

__all__ = ["Policy", "RandomPolicy", "RecoveryHeuristic"]
