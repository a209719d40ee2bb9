"""The rules that decide a claim of the paper from our results (the verdict rule of the package docstring)."""

from __future__ import annotations

from mudpit.experiments.evaluation.statistics import compare, mean_difference
from mudpit.experiments.report.document import interval_text


def restrict_to_tier(res: dict, tier: str) -> dict:
    """The result on the scenarios of one difficulty tier only."""
    return restrict_to_pits(res, {s["id"] for s in res["scenarios"] if s["tier"] == tier})


def restrict_to_pits(res: dict, ids: set[str]) -> dict:
    """The result on the scenarios whose ids are in ``ids`` only."""
    return {
        **res,
        "scenarios": [s for s in res["scenarios"] if s["id"] in ids],
        "episodes": [e for e in res["episodes"] if e["scenario"] in ids],
    }


def verdict_of(ci: list[float] | None, n_seeds: int, threshold: float) -> str:
    """The module docstring's rule for one pairwise claim: its CI against ``threshold`` (0.5 for a
    probability of improvement)."""
    if ci is None:
        return "inconclusive (not run)"
    if n_seeds < 2:
        return f"inconclusive ({n_seeds} seed{'s' * (n_seeds != 1)})"
    lo, _, hi = ci
    return "supported" if lo > threshold else "not supported" if hi < threshold else "inconclusive"


def gap_verdict(ci: list[float] | None, n_seeds: int, paper_gap: float) -> str:
    """The module docstring's rule for a gap claim: our S.R. difference's CI against the paper's gap."""
    if ci is None or n_seeds < 2:
        return verdict_of(ci, n_seeds, 0.0)
    lo, _, hi = ci
    if not lo <= paper_gap <= hi:
        return "not supported"
    return "supported" if lo > 0.0 else "inconclusive"


def pi_text(ci) -> str:
    return interval_text(ci, spec=".2f") if ci else "-"


def _pair(results, chosen, a_key, b_key, set_name, tier=None):
    """The results of the representatives of A and B on a set (on one tier), None where either is
    missing or the tier has no pits."""
    if a_key not in chosen or b_key not in chosen:
        return None
    a, b = results[chosen[a_key].name, set_name], results[chosen[b_key].name, set_name]
    if tier is not None:
        a, b = restrict_to_tier(a, tier), restrict_to_tier(b, tier)
    return (a, b) if a["scenarios"] else None


def pairwise(results, chosen, a_key, b_key, set_name, reps, tier=None):
    """(P(A > B) on success as [lo, point, hi] or None, the smaller seed count)."""
    pair = _pair(results, chosen, a_key, b_key, set_name, tier)
    if pair is None:
        return None, 0
    a, b = pair
    return compare(a, b, reps=reps)["success"], min(len(a["seeds"]), len(b["seeds"]))


def chain_verdict(verdicts: list[str]) -> str:
    """A chain of claims (an ordering): supported when every link is, not supported when any is not."""
    if all(v == "supported" for v in verdicts):
        return "supported"
    return "not supported" if "not supported" in verdicts else next(v for v in verdicts if v != "supported")


def sr_difference(results, chosen, a_key, b_key, set_name, reps):
    """(A's S.R. minus B's in points as [lo, point, hi] or None, the smaller seed count)."""
    pair = _pair(results, chosen, a_key, b_key, set_name)
    if pair is None:
        return None, 0
    a, b = pair
    ci = [None if v is None else 100.0 * v for v in mean_difference(a, b, "success", reps)]
    return ci, min(len(a["seeds"]), len(b["seeds"]))


def tampo_rank(sr_pct: float, results, chosen, set_name: str) -> int:
    """TAMPO's place (1 the best) among the paper's four algorithms on a set by mean S.R., were its
    mean S.R. ``sr_pct``: one plus the baselines run that beat it."""
    from mudpit.agents import registry

    others = [(a, "full") for a in registry.PAPER_ALGORITHMS if a != "tampo"]
    means = [results[chosen[k].name, set_name]["aggregate"]["sr_pct"]["mean"] for k in others if k in chosen]
    return 1 + sum(m > sr_pct for m in means)
