"""Figures across episodes and seeds: S.R., A.E.T., A.C.R. per seed, mean +- std, rliable's intervals.

These read the plain per-episode values of :mod:`mudpit.experiments.evaluate`'s result dict, so a
report can recompute them from the JSON files alone (:func:`compare` of two results is what it calls).
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from mudpit.terrain.scenarios import TIERS

#: Per-scenario scores the interval estimates and :func:`compare` use: success (0/1; its mean is the
#: S.R.), the peak climb as a fraction of the depth (1 where escaped: a normalised score in [0, 1] that
#: also ranks the failures), and the return.
SCORES = ("success", "climb_fraction", "return")
BOOTSTRAP_REPS = 2000


def finite_or_none(x) -> float | None:
    """A JSON value: the float rounded to 1e-6, None where it is NaN or infinite."""
    x = float(x)
    return round(x, 6) if math.isfinite(x) else None


def seed_summary(success, escape_time_s, returns, tiers) -> dict:
    """S.R. (%), A.E.T. (s, over successful episodes only; None without one), A.C.R. and S.R. per tier
    of one seed's episodes (arrays over the scenarios)."""
    success = np.asarray(success, bool)
    tiers = np.asarray(tiers)
    return {
        "sr_pct": finite_or_none(100.0 * np.mean(success)),
        "aet_s": finite_or_none(np.mean(np.asarray(escape_time_s)[success])) if success.any() else None,
        "acr": finite_or_none(np.mean(returns)),
        "successes": int(success.sum()),
        "sr_by_tier_pct": {
            t: finite_or_none(100.0 * np.mean(success[tiers == t])) for t in TIERS if np.any(tiers == t)
        },
    }


def mean_std(values) -> dict:
    """Mean +- std across seeds as the paper prints them. The std is the sample std (ddof 1): the seeds
    are a sample of what a new training seed gives. Seeds without a value (no success: no A.E.T.) are
    left out and counted in ``n``; std is None below two values."""
    x = np.asarray([v for v in values if v is not None], float)
    return {
        "mean": finite_or_none(x.mean()) if x.size else None,
        "std": finite_or_none(x.std(ddof=1)) if x.size > 1 else None,
        "n": int(x.size),
    }


def score_matrix(res: dict, score: str) -> np.ndarray:
    """(seeds, scenarios) matrix of one of :data:`SCORES` from a result dict."""
    if score not in SCORES:
        raise ValueError(f"unknown score {score!r}; valid: {', '.join(SCORES)}")
    depth = {s["id"]: s["depth"] for s in res["scenarios"]}
    index = {sid: j for j, sid in enumerate(depth)}
    m = np.full((len(res["seeds"]), len(depth)), np.nan)
    seed_row = {s: i for i, s in enumerate(res["seeds"])}
    for e in res["episodes"]:
        value = {
            "success": float(e["success"]),
            "climb_fraction": (e["peak_climb_m"] or 0.0) / depth[e["scenario"]],
            "return": e["return"] if e["return"] is not None else np.nan,
        }[score]
        m[seed_row[e["seed"]], index[e["scenario"]]] = value
    return m


def _rliable(reps: int):
    if not (isinstance(reps, int) and reps >= 1):
        raise ValueError(f"bootstrap replications must be an integer >= 1, got {reps!r}")
    try:
        from rliable import library, metrics
    except ImportError:
        raise ImportError("interval estimates need rliable: pip install 'mudpit[eval]'") from None
    return library, metrics


@contextlib.contextmanager
def _global_numpy_seed(seed: int):
    """rliable 1.2.0's stratified bootstraps draw their indices from NumPy's global generator (their
    ``random_state`` argument is ignored there), so a reproducible interval needs that generator seeded;
    the caller's global state is restored afterwards."""
    saved = np.random.get_state()  # noqa: NPY002 (the global generator is what rliable draws from)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def intervals(res: dict, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> dict:
    """Mean and IQM of each of :data:`SCORES` with 95 % stratified-bootstrap CIs over the seeds
    (rliable; scenarios are the tasks): {score: {"mean": [lo, point, hi], "iqm": [...]}}."""
    library, metrics = _rliable(reps)
    aggregate = lambda x: np.array([metrics.aggregate_mean(x), metrics.aggregate_iqm(x)])  # noqa: E731
    out = {}
    for score in SCORES:
        with _global_numpy_seed(seed):
            point, ci = library.get_interval_estimates({"x": score_matrix(res, score)}, aggregate, reps=reps)
        out[score] = {
            name: [
                finite_or_none(ci["x"][0, k]),
                finite_or_none(point["x"][k]),
                finite_or_none(ci["x"][1, k]),
            ]
            for k, name in enumerate(("mean", "iqm"))
        }
    return out


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """P(X > Y) averaged over the tasks (columns), ties counting half: rliable's
    ``metrics.probability_of_improvement`` (Mann-Whitney U / (n_x n_y) per task), vectorised. rliable's
    calls scipy once per task and bootstrap replicate, minutes for a 96-scenario set."""
    x, y = scores_x[:, None, :], scores_y[None, :, :]
    return float(np.mean(np.mean(x > y, axis=(0, 1)) + 0.5 * np.mean(x == y, axis=(0, 1))))


def _check_same_scenarios(run_a_results: dict, run_b_results: dict) -> None:
    ids_a = [s["id"] for s in run_a_results["scenarios"]]
    ids_b = [s["id"] for s in run_b_results["scenarios"]]
    if ids_a != ids_b:
        raise ValueError(
            f"compare needs results on the same scenarios ({len(ids_a)} vs {len(ids_b)} scenarios, "
            "or in another order)"
        )


def compare(run_a_results: dict, run_b_results: dict, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> dict:
    """P(A > B) of each of :data:`SCORES`: the probability of improvement (per scenario the probability
    that a seed of A beats a seed of B, ties counting half, averaged over the scenarios) with its 95 %
    stratified-bootstrap CI (rliable): {score: [lo, point, hi]}. Both results must cover the same
    scenarios."""
    _check_same_scenarios(run_a_results, run_b_results)
    matrices = {
        score: (score_matrix(run_a_results, score), score_matrix(run_b_results, score)) for score in SCORES
    }
    return {
        score: paired_interval(x, y, probability_of_improvement, reps, seed)
        for score, (x, y) in matrices.items()
    }


def mean_difference(run_a_results: dict, run_b_results: dict, score: str, reps: int = BOOTSTRAP_REPS, seed=0):
    """Mean of ``score`` of A minus that of B (e.g. the S.R. gap, as a fraction, for ``"success"``) with
    its 95 % stratified-bootstrap CI, resampled as :func:`compare` resamples: [lo, point, hi]."""
    _check_same_scenarios(run_a_results, run_b_results)
    difference = lambda x, y: np.mean(x) - np.mean(y)  # noqa: E731
    return paired_interval(
        score_matrix(run_a_results, score), score_matrix(run_b_results, score), difference, reps, seed
    )


def paired_interval(
    scores_x: np.ndarray, scores_y: np.ndarray, statistic, reps: int = BOOTSTRAP_REPS, seed=0
):
    """``statistic(X, Y)`` of two (runs, tasks) score matrices with its 95 % stratified-bootstrap CI
    (rliable; runs resampled within each task): [lo, point, hi]."""
    library, _ = _rliable(reps)
    with _global_numpy_seed(seed):
        point, ci = library.get_interval_estimates({"ab": [scores_x, scores_y]}, statistic, reps=reps)
    return [
        finite_or_none(np.ravel(ci["ab"])[0]),
        finite_or_none(np.ravel(point["ab"])[0]),
        finite_or_none(np.ravel(ci["ab"])[1]),
    ]
