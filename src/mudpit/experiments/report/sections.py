"""The report's sections on the runs: Table 6, the training curves, S.R. and A.E.T. per set and tier, the
ablations and the verdict on each claim."""

from __future__ import annotations

import itertools
import warnings

import numpy as np

from mudpit.agents import registry
from mudpit.experiments.evaluation.statistics import (
    intervals,
    mean_std,
    paired_interval,
    probability_of_improvement,
    score_matrix,
)
from mudpit.experiments.report.document import (
    SET_TITLES,
    Document,
    ci_pct,
    interval_text,
    new_figure,
    pm,
)
from mudpit.experiments.report.runs import REFERENCES, label_of, row_order, setting_of, trained_key
from mudpit.experiments.report.verdicts import (
    chain_verdict,
    gap_verdict,
    pairwise,
    pi_text,
    restrict_to_pits,
    sr_difference,
    tampo_rank,
    verdict_of,
)
from mudpit.tables import (
    PAPER_HARD_TIER_SR_PCT,
    PAPER_LATE_R_TAE_TAMPO,
    PAPER_TABLE6,
)
from mudpit.terrain.scenarios import TIERS, tier_thresholds
from mudpit.text import number

TAMPO = ("tampo", "full")
#: Fig. 14's inset averages episodes 8k-10k of 10k: the last fifth of the budget.
LATE_PHASE_FRACTION = 0.2
TRAINING_CURVE_BINS = 40


# ---- 1. Table 6 --------------------------------------------------------------------------------------------


def runs_table(doc: Document, runs, results, set_name: str):
    rows = []
    for run in runs:
        res = results[run.name, set_name]
        seeds = ", ".join(str(s) for s in res["seeds"])
        trained = run.trained
        rows.append([run.name, trained.algorithm, trained.variant, seeds, f"{trained.env_steps:,}",
                     f"{trained.episodes:,}", trained.provenance(res)])  # fmt: skip
    doc.table(
        ["run", "algorithm", "variant", "seeds", "env steps per seed", "episodes", "run description"], rows
    )


def table6(doc: Document, runs, results, sets, references=REFERENCES):
    doc.heading("Table 6: success rate, escape time, cumulative reward")
    doc.text(
        "Ours: mean ± sample std across the run's seeds (the mean-action policy of each seed on every pit "
        "of the set). Paper: Table 6 as printed. S.R. in %, A.E.T. in s over successful episodes only, "
        "A.C.R. the mean return. heuristic: the recovery heuristic (deterministic, one episode per pit); "
        "ceiling: per pit the best of the scripted manoeuvre family and the heuristic (an escape beats "
        "none, then the earlier escape, then the higher climb), without the CEM planner; straight: the "
        "full-throttle straight climb; oscillation-A-Ps: full throttle with the steering action A sin(2 pi "
        "t / P s), open loop (the world's check on itself: weaving blind should not beat a learned policy). "
        "Runs trained with `--set` overrides are in the sensitivity section, not here."
    )
    by_key: dict = {}
    for run in runs:
        by_key.setdefault(trained_key(run), []).append(run)
    keys = row_order() + [k for k in by_key if k not in row_order()]
    header = ["algorithm", "run", "seeds", "S.R. %", "paper S.R. %", "A.E.T. s", "paper A.E.T. s", "A.C.R.",
              "paper A.C.R."]  # fmt: skip
    for s in sets:
        rows = []
        for key in keys:
            paper = PAPER_TABLE6.get((label_of(key), s)) if key[1] == "full" else None
            paper_cells = (
                [f"{paper.sr_pct:.2f} ± {paper.sr_std:.2f}", f"{paper.aet_s:.2f} ± {paper.aet_std:.2f}",
                 f"{paper.acr:.2f}"] if paper else ["-"] * 3
            )  # fmt: skip
            for run in by_key.get(key, [None]):
                agg = results[run.name, s]["aggregate"] if run else None
                ours = (
                    [pm(agg["sr_pct"]), pm(agg["aet_s"]), pm(agg["acr"], ".1f")] if agg else ["not run"] * 3
                )
                rows.append(
                    [
                        label_of(key),
                        run.name if run else "not run",
                        str(run.trained.n_seeds) if run else "-",
                        ours[0],
                        paper_cells[0],
                        ours[1],
                        paper_cells[1],
                        ours[2],
                        paper_cells[2],
                    ]
                )
        for name in references:
            agg = results[name, s]["aggregate"]
            rows.append([name, "(reference)", "1", pm(agg["sr_pct"]), "-", pm(agg["aet_s"]), "-",
                         pm(agg["acr"], ".1f"), "-"])  # fmt: skip
        doc.heading(f"{SET_TITLES[s]} set ({len(results['heuristic', s]['scenarios'])} pits)", 3)
        doc.table(header, rows)


# ---- 2. training curves ------------------------------------------------------------------------------------


def binned_curves(log: dict, total_steps: int, bins: int = TRAINING_CURVE_BINS) -> dict[str, np.ndarray]:
    """Per seed the mean success and return of the episodes that ended in each of ``bins`` equal slices
    of the step budget (NaN for a slice without one), and the slice centres: {steps, success, return}
    with (seeds, bins) values."""
    edges = np.linspace(0, max(total_steps, 1), bins + 1)
    seeds = list(dict.fromkeys(int(s) for s in log["seed"]))
    slot = np.clip(np.searchsorted(edges, log["env_steps"], side="left") - 1, 0, bins - 1)
    out = {"steps": 0.5 * (edges[1:] + edges[:-1])}
    for column, name in (("success", "success"), ("episode_return", "return")):
        values = np.full((len(seeds), bins), np.nan)
        for i, seed in enumerate(seeds):
            mine = log["seed"] == seed
            total = np.bincount(slot[mine], weights=log[column][mine].astype(float), minlength=bins)
            count = np.bincount(slot[mine], minlength=bins)
            values[i] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        out[name] = values
    return out


def late_phase_r_tae(log: dict, total_steps: int) -> dict:
    """Mean R_TAE per episode over the last :data:`LATE_PHASE_FRACTION` of the steps, per seed, and
    its mean +- std across seeds."""
    late = log["env_steps"] > (1.0 - LATE_PHASE_FRACTION) * total_steps
    per_seed = [
        float(np.mean(log["r_tae"][late & (log["seed"] == s)]))
        for s in dict.fromkeys(int(s) for s in log["seed"])
        if np.any(late & (log["seed"] == s))
    ]
    return {"per_seed": per_seed, **mean_std(per_seed)}


def _band(ax, x, values, label):
    with warnings.catch_warnings():  # a slice no seed finished an episode in stays a gap (NaN)
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(values, axis=0)
        std = np.nanstd(values, axis=0, ddof=1) if values.shape[0] > 1 else np.zeros_like(mean)
    line = ax.plot(x, mean, label=label)[0]
    ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)


def training_section(doc: Document, chosen: dict, keys, title: str, figure_name: str, caption: str):
    present = [(key, chosen[key]) for key in keys if key in chosen]
    if not present:
        doc.text(f"{title}: no run.")
        return
    logs = {key: run.training_log() for key, run in present}
    missing = [run.name for key, run in present if logs[key] is None]
    if missing:
        doc.text(
            f"{title}: the training curve of {', '.join(missing)} is not in the export (exported before "
            "exports carried their training log; `mudpit export` from the run directory adds it)."
        )
    present = [(key, run) for key, run in present if logs[key] is not None]
    if not present:
        return
    fig = new_figure((10, 3.6))
    ax_sr, ax_ret = fig.subplots(1, 2)
    rows = []
    for key, run in present:
        log = logs[key]
        curves = binned_curves(log, run.trained.env_steps)
        _band(ax_sr, curves["steps"], 100 * curves["success"], label_of(key))
        _band(ax_ret, curves["steps"], curves["return"], label_of(key))
        late = late_phase_r_tae(log, run.trained.env_steps)
        rows.append(
            [
                label_of(key),
                run.name,
                str(run.trained.n_seeds),
                f"{run.trained.env_steps:,}",
                f"{len(log['seed']):,}",
                pm(late, ".3f"),
            ]
        )
    for ax, what in ((ax_sr, "training success rate (%)"), (ax_ret, "episode return")):
        ax.set_xlabel("environment steps per seed")
        ax.set_ylabel(what)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    doc.figure(fig, figure_name, caption)
    doc.table(["algorithm", "run", "seeds", "env steps per seed", "episodes", "late-phase mean R_TAE"], rows)


# ---- 3. S.R. and A.E.T. per set, per tier ------------------------------------------------------------------


def bar_groups(ax, groups: list[str], series: dict[str, tuple[list, list]], ylabel: str):
    """Grouped bars: one group per entry of ``groups``, one bar per series (means, errors)."""
    width = 0.8 / max(len(series), 1)
    for k, (name, (means, errors)) in enumerate(series.items()):
        x = np.arange(len(groups)) + (k - (len(series) - 1) / 2) * width
        m = np.array([np.nan if v is None else v for v in means], float)
        e = np.array([0.0 if v is None else v for v in errors], float)
        ax.bar(x, m, width, yerr=e if np.any(e > 0) else None, capsize=2, label=name)
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7)


def performance_section(doc: Document, chosen: dict, results, sets, keys, names: dict, references=REFERENCES):
    """S.R. / A.E.T. per set with rliable intervals (Figs. 15-16 or 19) and S.R. per tier (17 or 20)."""
    present = [k for k in keys if k in chosen]
    entries = [(label_of(k), chosen[k].name) for k in present] + [(r, r) for r in references]
    fig = new_figure((10, 3.6))
    ax_sr, ax_aet = fig.subplots(1, 2)
    sr = {
        lbl: (
            [results[n, s]["aggregate"]["sr_pct"]["mean"] for s in sets],
            [results[n, s]["aggregate"]["sr_pct"]["std"] for s in sets],
        )
        for lbl, n in entries
    }
    aet = {
        lbl: (
            [results[n, s]["aggregate"]["aet_s"]["mean"] for s in sets],
            [results[n, s]["aggregate"]["aet_s"]["std"] for s in sets],
        )
        for lbl, n in entries
    }
    groups = [SET_TITLES.get(s, s) for s in sets]
    bar_groups(ax_sr, groups, sr, "S.R. (%)")
    bar_groups(ax_aet, groups, aet, "A.E.T. (s, successes)")
    doc.figure(
        fig, names["sets"], f"S.R. and A.E.T. per test set: mean ± std across seeds ({names['figs']})."
    )
    rows = []
    for lbl, n in entries:
        for s in sets:
            est = (results[n, s].get("intervals") or {}).get("success")
            rows.append(
                [lbl, s, pm(results[n, s]["aggregate"]["sr_pct"])]
                + ([ci_pct(est["iqm"]), ci_pct(est["mean"])] if est else ["-", "-"])
            )
    doc.table(
        ["algorithm", "set", "S.R. % mean ± std", "S.R. IQM % [95 % CI]", "S.R. mean % [95 % CI]"], rows
    )
    if "extrap" not in sets:
        return
    lo, hi = tier_thresholds()
    tiers = [
        t for t in TIERS if any(t in results[n, "extrap"]["aggregate"]["sr_by_tier_pct"] for _, n in entries)
    ]
    fig = new_figure((6.4, 3.6))
    ax = fig.add_subplot()
    by_tier = {
        lbl: (
            [results[n, "extrap"]["aggregate"]["sr_by_tier_pct"].get(t, {}).get("mean") for t in tiers],
            [results[n, "extrap"]["aggregate"]["sr_by_tier_pct"].get(t, {}).get("std") for t in tiers],
        )
        for lbl, n in entries
    }
    bar_groups(ax, tiers, by_tier, "S.R. (%)")
    doc.figure(
        fig,
        names["tiers"],
        f"S.R. per difficulty tercile on the extrapolation set ({names['tier_fig']}); Eq. (44) difficulty "
        f"D: easy D < {lo:.4f}, medium {lo:.4f} <= D < {hi:.4f}, hard D >= {hi:.4f}.",
    )


# ---- 4. ablations and the verdict ---------------------------------------------------------------


def ablation_section(doc: Document, chosen, results, sets, reps):
    doc.heading("Ablation study (Figs. 18-20)")
    ablations = [k for k in row_order() if k[0] == "tampo" and k[1] != "full"]
    training_section(
        doc,
        chosen,
        [("tampo", "full"), *ablations],
        "Ablation training",
        "fig18_ablation_training",
        "Training curves of full TAMPO and its ablations (Fig. 18): mean across seeds, band ± 1 std.",
    )
    if not any(k in chosen for k in ablations):
        doc.text("No ablation was run: every ablation reads 'not run'.")
    performance_section(
        doc,
        chosen,
        results,
        sets,
        [("tampo", "full"), *ablations],
        {
            "sets": "fig19_ablation_sets",
            "figs": "Fig. 19",
            "tiers": "fig20_ablation_tiers",
            "tier_fig": "Fig. 20",
        },
        references=(),
    )
    doc.text("The probability that full TAMPO beats each variant is in the next section's table.")


def paired_section(doc: Document, chosen, results, sets, reps):
    """P(TAMPO > X) with its interval for every baseline and every ablation X, and the S.R. gap."""
    doc.heading("TAMPO against each baseline and each ablation")
    doc.text(
        "P(TAMPO > X): the probability of improvement on success (per pit the chance that a seed of full "
        "TAMPO escapes where a seed of X does not, ties half, averaged over the pits) with its 95 % "
        "stratified-bootstrap CI; the S.R. difference TAMPO - X in points with its CI, resampled alike; "
        "'TAMPO better' reads P by the verdict rule (below)."
    )
    rows = []
    for key in [k for k in row_order() if k != TAMPO]:
        for s in sets:
            ci, n = pairwise(results, chosen, TAMPO, key, s, reps)
            diff, _ = sr_difference(results, chosen, TAMPO, key, s, reps)
            run = TAMPO in chosen and key in chosen
            rows.append(
                [label_of(key), s, pi_text(ci), interval_text(diff) if diff else "-",
                 verdict_of(ci, n, 0.5) if run else "not run"]
            )  # fmt: skip
    doc.table(
        ["X", "set", "P(TAMPO > X) on success [95 % CI]", "S.R. TAMPO - X, points [95 % CI]", "TAMPO better"],
        rows,
    )


def beyond_straight_section(doc: Document, chosen, sensitive, results, sets, references, reps):
    """Each policy's S.R. on the pits the full-throttle straight climb escapes and on the others.

    The straight climb is the world's floor for learning: a policy that escapes only its pits has
    learned to drive straight, whatever its S.R.; the others are where steering, reversing and throttle
    control pay. The sensitivity runs are rows too, labelled by their overrides, so that a setting that
    moves a policy off the straight climb shows. Left out where the references are (``--no-ceiling``)."""
    if "straight" not in references:
        return
    doc.heading("Beyond the straight climb")
    doc.text(
        "Each policy's S.R. on the pits of the set that the full-throttle straight climb escapes, and on "
        "the others, with its 95 % stratified-bootstrap CI over the seeds; the last column counts the "
        "others that at least one seed escapes. A learned policy that escapes nothing beyond the "
        "straight climb's pits has learned to drive straight."
    )
    rows = []
    for s in sets:
        straight = results["straight", s]
        escaped = {e["scenario"] for e in straight["episodes"] if e["success"]}
        others = {x["id"] for x in straight["scenarios"]} - escaped
        for label, name in policy_rows(chosen, sensitive, references, leave_out="straight"):
            on, off = restrict_to_pits(results[name, s], escaped), restrict_to_pits(results[name, s], others)
            reached = {e["scenario"] for e in off["episodes"] if e["success"]}
            rows.append(
                [label, s, str(len(results[name, s]["seeds"])),
                 f"{100.0 * np.mean([e['success'] for e in on['episodes']]):.1f}" if escaped else "-",
                 ci_pct(intervals(off, reps)["success"]["mean"]) if others else "-",
                 f"{len(reached)} of {len(others)}"]
            )  # fmt: skip
    doc.table(
        ["policy", "set", "seeds", "S.R. on the straight climb's pits %",
         "S.R. on the other pits % [95 % CI]", "other pits escaped by a seed"],
        rows,
    )  # fmt: skip


def policy_rows(chosen, sensitive, references, leave_out: str) -> list[tuple[str, str]]:
    """(label, result name) of every policy a per-pit table has a row for: the report's runs, the
    sensitivity runs labelled by their overrides, and the references but ``leave_out``."""
    rows = [(label_of(k), chosen[k].name) for k in row_order() if k in chosen]
    rows += [(f"{label_of(trained_key(r))} {setting_text(r, chosen)}", r.name) for r in sensitive]
    return rows + [(name, name) for name in references if name != leave_out]


def pit_shares(result: dict) -> dict[str, float]:
    """Per pit, the share of the result's seeds that escape it (the columns of its success matrix)."""
    shares = np.nanmean(score_matrix(result, "success"), axis=0)
    return {s["id"]: float(x) for s, x in zip(result["scenarios"], shares, strict=True)}


def against_ceiling_section(doc: Document, chosen, sensitive, results, sets, references):
    """Pit by pit against the ceiling: the ceiling's pits a policy escapes, the pits it escapes that the
    ceiling does not, and the ceiling's pits it leaves. A policy escapes a pit when most of its seeds do
    (more than half); the ceiling (one deterministic run per pit) when it does at all."""
    if "ceiling" not in references:
        return
    doc.heading("Against the ceiling, pit by pit")
    doc.text(
        "Per pit, a policy escapes it when more than half of its seeds do. The ceiling is Table 6's, per "
        "pit the best of the scripted manoeuvres and the heuristic: the second column counts the "
        "ceiling's pits the policy escapes too, the third the pits it escapes that the ceiling does not "
        "(the first of them named), the last the ceiling's pits it does not escape."
    )
    rows = []
    for s in sets:
        ceiling = {pit for pit, share in pit_shares(results["ceiling", s]).items() if share > 0}
        for label, name in policy_rows(chosen, sensitive, references, leave_out="ceiling"):
            escaped = {pit for pit, share in pit_shares(results[name, s]).items() if share > 0.5}
            beyond = sorted(escaped - ceiling)
            named = f" ({', '.join(beyond[:3])}{', ...' if len(beyond) > 3 else ''})" if beyond else ""
            rows.append(
                [label, s, str(len(results[name, s]["seeds"])), f"{len(escaped & ceiling)} of {len(ceiling)}",
                 f"{len(beyond)}{named}", str(len(ceiling - escaped))]
            )  # fmt: skip
    doc.table(
        ["policy", "set", "seeds", "the ceiling's pits escaped", "pits escaped beyond the ceiling",
         "the ceiling's pits left"],
        rows,
    )  # fmt: skip


# ---- 4b. the sensitivity runs ---------------------------------------------------------------------------


def sensitivity_rows(sensitive, chosen, results, set_name: str) -> list[tuple[str, object, int | None]]:
    """(setting, run, TAMPO's rank were the run TAMPO) for the representative TAMPO run and every
    sensitivity run of full TAMPO on a set; the rank is None where a run is of another algorithm."""
    rows = [("the report's run", chosen[TAMPO])] if TAMPO in chosen else []
    rows += [(setting_text(r, chosen), r) for r in sensitive]
    out = []
    for setting, run in rows:
        mean = results[run.name, set_name]["aggregate"]["sr_pct"]["mean"]
        is_tampo = trained_key(run) == TAMPO
        out.append((setting, run, tampo_rank(mean, results, chosen, set_name) if is_tampo else None))
    return out


def overrides_text(overrides: dict) -> str:
    return " ".join(f"--set {k}={v}" for k, v in overrides.items())


def setting_text(run, chosen) -> str:
    """A sensitivity run's overrides against the representative run of what it trained."""
    return overrides_text(setting_of(run, chosen[trained_key(run)]))


def sensitivity_section(doc: Document, sensitive, chosen, results, sets):
    """The runs trained with ``--set`` overrides beside the run at the defaults: S.R. with intervals and
    the rank TAMPO would have with each setting."""
    if not sensitive:
        return
    doc.heading("Sensitivity: runs with overridden hyperparameters")
    doc.text(
        "Each row a run trained with the `--set` overrides it names, against the run of its algorithm "
        "that the rest of the report uses (the first row, TAMPO's). S.R. mean and IQM over its seeds and "
        "pits with 95 % stratified-bootstrap CIs; rank: full TAMPO's place among TAMPO, SAC, PPO and "
        "DDPG by mean S.R. on the set, were this run TAMPO (1 the best; '-' for a run of another "
        "algorithm or variant)."
    )
    rows = []
    for s in sets:
        for setting, run, rank in sensitivity_rows(sensitive, chosen, results, s):
            res = results[run.name, s]
            est = (res.get("intervals") or {}).get("success")
            rows.append(
                [run.name, setting, str(run.trained.n_seeds), s, pm(res["aggregate"]["sr_pct"]),
                 ci_pct(est["mean"]) if est else "-", ci_pct(est["iqm"]) if est else "-",
                 "-" if rank is None else str(rank)]
            )  # fmt: skip
    doc.table(
        ["run", "setting", "seeds", "set", "S.R. % mean ± std", "S.R. mean % [95 % CI]",
         "S.R. IQM % [95 % CI]", "TAMPO's rank"],
        rows,
    )  # fmt: skip


def rank_claims(sensitive, chosen, results, sets) -> list[list[str]]:
    """Per set: does TAMPO's rank among the four hold across its sensitivity runs? (Not a claim of the
    paper: how far the verdict rests on one setting of TAMPO's hyperparameters.)"""
    rows = []
    for s in sets:
        ranked = [(setting, rank) for setting, _, rank in sensitivity_rows(sensitive, chosen, results, s)]
        ranked = [(setting, rank) for setting, rank in ranked if rank is not None]
        if len(ranked) < 2:
            continue
        figure = "; ".join(f"{setting}: {rank}" for setting, rank in ranked)
        holds = len({rank for _, rank in ranked}) == 1
        rows.append(
            [f"TAMPO's rank on {s} holds across its sensitivity runs (ours, not the paper's)", figure,
             "holds" if holds else "changes"]
        )  # fmt: skip
    return rows


def late_r_tae_claims(chosen, order, reps: int) -> list[list[str]]:
    """Fig. 14's inset: TAMPO's late-phase mean R_TAE beats each baseline's (seeds as the runs of one
    task, the probability of improvement's rule)."""
    logs = {k: chosen[k].training_log() for k in order if k in chosen}
    late = {
        k: late_phase_r_tae(log, chosen[k].trained.env_steps) for k, log in logs.items() if log is not None
    }
    rows, links = [], []
    for b in order[1:]:
        ci, n = None, 0
        if order[0] in late and b in late:
            x, y = (np.asarray(late[k]["per_seed"])[:, None] for k in (order[0], b))
            ci, n = paired_interval(x, y, probability_of_improvement, reps), min(len(x), len(y))
        both_run = order[0] in logs and b in logs
        links.append("inconclusive (no training log)" if both_run and ci is None else verdict_of(ci, n, 0.5))
        ours = " vs ".join(number(late[k]["mean"], ".2f") if k in late else "-" for k in (order[0], b))
        rows.append(
            [f"TAMPO > {label_of(b)} in late-phase mean R_TAE", f"{ours}; P = {pi_text(ci)}", links[-1]]
        )
    rows.append([f"TAMPO has the highest late-phase mean R_TAE (paper ≈ {PAPER_LATE_R_TAE_TAMPO})",
                 "every comparison above", chain_verdict(links)])  # fmt: skip
    return rows


def verdict_section(doc: Document, chosen, results, sets, reps, sensitive=()):
    doc.heading("Verdict on the paper's claims")
    doc.text(
        "Rule: a claim 'A beats B' is supported when the 95 % stratified-bootstrap CI of the probability of "
        "improvement P(A > B) on success (per pit the chance that a seed of A escapes where a seed of B "
        "does not, ties half, averaged over the pits) lies above 0.5, not supported when it lies below 0.5, "
        "inconclusive otherwise; with fewer than two seeds on a side, or a run missing, it is "
        "'inconclusive (n seeds)' or 'inconclusive (not run)'. A gap claim is supported when the CI of our "
        "S.R. difference holds the paper's gap and excludes 0, not supported when it excludes the paper's "
        "gap, inconclusive when it holds both. A chain (ordering) is supported when every link is, not "
        "supported when any link is not, inconclusive otherwise. The last rows, where sensitivity runs "
        "exist, are not the paper's claims: whether TAMPO's rank by mean S.R. is the same with each setting "
        "(holds) or not (changes)."
    )
    order = [(a, "full") for a in registry.PAPER_ALGORITHMS]
    rows = []

    for s in sets:
        links = []
        for a, b in itertools.pairwise(order):
            ci, n = pairwise(results, chosen, a, b, s, reps)
            links.append(verdict_of(ci, n, 0.5))
            rows.append([f"{label_of(a)} > {label_of(b)} in S.R. on {s}", f"P = {pi_text(ci)}", links[-1]])
        rows.append([f"ordering TAMPO > SAC > PPO > DDPG on {s}", "every link above", chain_verdict(links)])
        for b in order[1:]:
            paper_a, paper_b = PAPER_TABLE6.get(("TAMPO", s)), PAPER_TABLE6.get((label_of(b), s))
            if paper_a is None or paper_b is None:
                continue
            paper_gap = paper_a.sr_pct - paper_b.sr_pct
            ci, n = sr_difference(results, chosen, TAMPO, b, s, reps)
            verdict = gap_verdict(ci, n, paper_gap)
            ours = f"ours {interval_text(ci)}" if ci else "ours -"
            rows.append(
                [f"TAMPO's S.R. gap over {label_of(b)} on {s} is {paper_gap:.2f} points", ours, verdict]
            )
    if "extrap" in sets:
        links = []
        for b in order[1:]:
            ci, n = pairwise(results, chosen, ("tampo", "full"), b, "extrap", reps, tier="hard")
            links.append(verdict_of(ci, n, 0.5))
            rows.append(
                [f"TAMPO > {label_of(b)} in the hard tercile (extrap)", f"P = {pi_text(ci)}", links[-1]]
            )
        rows.append(
            [
                f"TAMPO has the highest hard-tercile S.R. (paper {PAPER_HARD_TIER_SR_PCT['TAMPO']:.2f} %)",
                "every comparison above",
                chain_verdict(links),
            ]
        )
    rows += late_r_tae_claims(chosen, order, reps)
    for key in [k for k in row_order() if k[0] == "tampo" and k[1] != "full"]:
        for s in sets:
            ci, n = pairwise(results, chosen, ("tampo", "full"), key, s, reps)
            rows.append(
                [
                    f"{label_of(key)} has a lower S.R. than full TAMPO on {s}",
                    f"P(full > variant) = {pi_text(ci)}",
                    verdict_of(ci, n, 0.5),
                ]
            )
    rows += rank_claims(sensitive, chosen, results, sets)
    doc.table(["claim", "our figure", "verdict"], rows)
