"""The whole report: every evaluation, then every section, in one document."""

from __future__ import annotations

import time
from pathlib import Path

from mudpit.agents import registry
from mudpit.experiments.evaluation.statistics import BOOTSTRAP_REPS
from mudpit.experiments.report.cache import EVAL_SETS, ProgressLog, common_config, evaluate_all
from mudpit.experiments.report.document import Document
from mudpit.experiments.report.maps import maps_section
from mudpit.experiments.report.runs import REFERENCES, find_runs, representatives, sensitivity_runs
from mudpit.experiments.report.sections import (
    LATE_PHASE_FRACTION,
    ablation_section,
    against_ceiling_section,
    beyond_straight_section,
    paired_section,
    performance_section,
    runs_table,
    sensitivity_section,
    table6,
    training_section,
    verdict_section,
)
from mudpit.experiments.report.typical import typical_section
from mudpit.experiments.store.files import atomic_write_text
from mudpit.experiments.store.world import default_world

# ---- the whole report --------------------------------------------------------------------------------------


def write_report(
    runs_dir: Path,
    out_dir: Path,
    *,
    reps: int = BOOTSTRAP_REPS,
    progress: bool = True,
    sets: tuple[str, ...] = EVAL_SETS,
    scenario_limit: int | None = None,
    ceiling: bool = True,
) -> Path:
    """Evaluate every run under ``runs_dir`` (reusing ``out_dir/eval``'s cache where it holds) and write
    ``out_dir/report.md``, ``out_dir/report.html`` and ``out_dir/figures``; returns the Markdown's path.

    ``reps``: bootstrap replications of every interval. ``sets`` and ``scenario_limit`` (the first N
    pits of each set) restrict the evaluation for tests and quick looks; such a report says so at its
    top, and its cached evaluations are not reused by a full one. ``ceiling=False`` leaves the ceiling
    out (the report says so). Progress lines go to stderr."""
    runs_dir, out_dir = Path(runs_dir), Path(out_dir)
    sets = tuple(sets)
    if not sets or any(s not in EVAL_SETS for s in sets) or len(set(sets)) != len(sets):
        raise ValueError(f"sets must be distinct test sets among {EVAL_SETS}, got {sets}")
    if scenario_limit is not None and not (isinstance(scenario_limit, int) and scenario_limit >= 1):
        raise ValueError(f"scenario_limit must be a positive integer or None, got {scenario_limit!r}")
    if not (isinstance(reps, int) and reps >= 1):
        raise ValueError(f"--reps must be an integer >= 1 (the report's intervals need them), got {reps!r}")
    t0 = time.perf_counter()
    say = ProgressLog(out_dir, progress)
    runs = find_runs(runs_dir)
    config = common_config(runs)
    say(f"report on {len(runs)} run(s) under {runs_dir}: {', '.join(r.name for r in runs) or 'none'}")
    references = REFERENCES if ceiling else ("heuristic",)
    # the bar's steps: every evaluation, then every section of the document
    sections = 5 + ("extrap" in sets)
    with say.steps(len(sets) * (len(references) + len(runs)) + sections):
        path = _evaluate_and_write(say, runs_dir, runs, config, references, sets, scenario_limit, reps, t0)
    figures = len(list((out_dir / "figures").glob("*.png")))
    say(f"wrote {path}, {out_dir / 'report.html'} and {figures} figures")
    return path


def _evaluate_and_write(say, runs_dir, runs, config, references, sets, scenario_limit, reps, t0) -> Path:
    """:func:`write_report`'s evaluations and document under ``say.out_dir``, each a step of its bar."""
    out_dir, ceiling = say.out_dir, "ceiling" in references
    results = evaluate_all(runs, config, sets, scenario_limit, reps, say, references)
    chosen = representatives(runs)
    sensitive = sensitivity_runs(runs, chosen)

    doc = Document(out_dir / "figures")
    import mudpit

    doc.heading("MudPit reproduction report", 1)
    doc.text(
        f"mudpit {mudpit.__version__}; runs under {runs_dir}: {len(runs)}; test sets: {', '.join(sets)}"
        + (f" (SUBSET: the first {scenario_limit} pits of each set only)" if scenario_limit else "")
        + f"; MDP T_max {config.t_max} steps of {config.dt} s; bootstrap replications {reps}; vehicle "
        f"world {default_world()}."
        + (
            ""
            if ceiling
            else " The ceiling and the open-loop references are LEFT OUT of this report (`mudpit report "
            "--no-ceiling`, or `mudpit run` without --ceiling): the ceiling's scripted manoeuvres and the "
            "heuristic on every pit cost many policy evaluations per set."
        )
    )
    runs_table(doc, runs, results, sets[0])
    table6(doc, [r for r in runs if r not in sensitive], results, sets, references)
    doc.heading("Training curves (Fig. 14)")
    with say.step("training curves (Fig. 14)"):
        training_section(
            doc,
            chosen,
            [(a, "full") for a in registry.PAPER_ALGORITHMS],
            "Training",
            "fig14_training",
            "Training success rate and episode return against environment steps (Fig. 14): mean "
            "across seeds over 40 equal slices of the budget, band ± 1 std; late phase: the last "
            f"{LATE_PHASE_FRACTION:.0%} of the steps (the paper's episodes 8k-10k).",
        )
    doc.heading("S.R. and A.E.T. per test set (Figs. 15-17)")
    with say.step("S.R. and A.E.T. per test set (Figs. 15-17)"):
        performance_section(
            doc,
            chosen,
            results,
            sets,
            [(a, "full") for a in registry.PAPER_ALGORITHMS],
            {"sets": "fig15_16_sets", "figs": "Figs. 15-16", "tiers": "fig17_tiers", "tier_fig": "Fig. 17"},
            references,
        )
    with say.step("ablations (Figs. 18-20)"):
        ablation_section(doc, chosen, results, sets, reps)
    paired_section(doc, chosen, results, sets, reps)
    beyond_straight_section(doc, chosen, sensitive, results, sets, references, reps)
    against_ceiling_section(doc, chosen, sensitive, results, sets, references)
    sensitivity_section(doc, sensitive, chosen, results, sets)
    with say.step("typical pits (Figs. 21-32)"):
        typical_section(doc, chosen, config, say)
    if "extrap" in sets:
        with say.step("performance maps (Figs. 33-38)"):
            maps_section(doc, chosen, results)
    with say.step("verdict on the paper's claims"):
        verdict_section(doc, chosen, results, sets, reps, sensitive)
    doc.text(
        f"Evaluations computed this time: {len(say.evaluated)}; reused from {out_dir / 'eval'}: "
        f"{len(say.reused)}; report written in {time.perf_counter() - t0:.0f} s."
    )
    atomic_write_text(out_dir / "report.html", doc.html("MudPit reproduction report"))
    return atomic_write_text(out_dir / "report.md", doc.markdown())
