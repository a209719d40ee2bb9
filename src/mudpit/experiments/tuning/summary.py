"""A study's summary: every trial's row, the best and the as-printed settings side by side, each
parameter's importance (Optuna's PED-ANOVA, which needs numpy alone) and a plot of the trials.

``mudpit tune ... --summary`` writes ``summary.json``, ``summary.md`` and ``trials.png`` into ``--out``
(the study is read from its storage and not changed), and ``preset.json``: the best trial's overrides
in the form ``mudpit train --preset FILE`` reads.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from mudpit.experiments.store.files import atomic_write_text, save_figure
from mudpit.experiments.training.presets import preset_record
from mudpit.experiments.tuning.study import INTERRUPTED, StudySpec, ended, open_study


def _row(t) -> dict:
    return {
        "number": t.number,
        "state": t.state.name.lower(),
        "score": t.value,
        "params": t.params,
        "overrides": t.user_attrs.get("overrides"),
        "validation": t.user_attrs.get("validation"),
        "training_success": t.user_attrs.get("training_success"),
        "wall_s": t.user_attrs.get("wall_s"),
        "as_printed": bool(t.user_attrs.get("as_printed")),
        "error": t.user_attrs.get("error"),
        "commit": t.user_attrs.get("commit"),
        "retry_of": t.system_attrs.get("failed_trial"),
        "interrupted": bool(t.user_attrs.get(INTERRUPTED)),
    }


def importances(study) -> dict[str, float] | None:
    """PED-ANOVA importances over the completed trials, None while too few have completed."""
    import optuna
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    if sum(t.state == TrialState.COMPLETE for t in trials) < 4 or not any(t.params for t in trials):
        return None  # too few, or nothing searched (a preset's score: mudpit tune --preset --trials 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PED-ANOVA is marked experimental
        evaluator = optuna.importance.PedAnovaImportanceEvaluator()
        return {
            k: round(float(v), 4)
            for k, v in optuna.importance.get_param_importances(study, evaluator=evaluator).items()
        }


def summary(study) -> dict:
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    rows = [_row(t) for t in trials]
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    best = max(complete, key=lambda t: t.value) if complete else None
    printed = [r for r in rows if r["as_printed"] and r["state"] == "complete"]
    starts = [t.datetime_start for t in trials if t.datetime_start]
    ends = [t.datetime_complete for t in trials if t.datetime_complete]
    return {
        "study": study.study_name,
        "identity": study.user_attrs.get("identity"),
        "commit": study.user_attrs.get("commit"),
        "ended_trials": sum(ended(t) for t in trials),
        "states": {s.name.lower(): sum(t.state == s for t in trials) for s in TrialState},
        "best": _row(best) if best else None,
        "as_printed": printed[0] if printed else None,
        "importances": importances(study),
        "trial_wall_s": round(sum(r["wall_s"] or 0.0 for r in rows), 1),
        "study_wall_s": round((max(ends) - min(starts)).total_seconds(), 1) if starts and ends else None,
        "trials": rows,
    }


def _settings_text(params: dict) -> str:
    return ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in params.items())


def _markdown(s: dict) -> str:
    ident = s["identity"] or {}
    lines = [
        f"# Study {s['study']}",
        "",
        f"{ident.get('episodes')} episodes and seeds {ident.get('seeds')} per trial; "
        f"fixed: {ident.get('fixed')}; "
        f"validation pits: {ident.get('validation')}; started at commit {s['commit']}.",
        f"Trials ended: {s['ended_trials']} ({', '.join(f'{k} {v}' for k, v in s['states'].items() if v)}); "
        f"trial wall time {s['trial_wall_s']:.0f} s, study wall time {s['study_wall_s'] or 0:.0f} s.",
        "",
        "| trial | state | score | validation S.R. % per seed | wall s | settings |",
        "|--:|---|--:|---|--:|---|",
    ]
    for r in s["trials"]:
        score = "" if r["score"] is None else f"{r['score']:.2f}"
        sr = ", ".join(f"{v['sr_pct']:.1f}" for v in r["validation"] or [])
        note = " (as printed)" if r["as_printed"] else ""
        note += " (interrupted: runs again)" if r["interrupted"] and r["state"] == "fail" else ""
        note += f" (retry of {r['retry_of']})" if r["retry_of"] is not None else ""
        error = f" error: {r['error']}" if r["error"] else ""
        wall, settings = r["wall_s"] or "", _settings_text(r["params"])
        lines.append(f"| {r['number']} | {r['state']}{note} | {score} | {sr} | {wall} | {settings}{error} |")
    if s["importances"]:
        lines += [
            "",
            "Importances (PED-ANOVA): " + ", ".join(f"{k} {v:.3f}" for k, v in s["importances"].items()),
        ]
    return "\n".join(lines) + "\n"


def _plot(study, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the matplotlib plots are marked experimental
        ax = optuna.visualization.matplotlib.plot_optimization_history(study)
    ax.set_ylabel("validation score (S.R. % - 0.01 A.E.T. s)")
    ax.set_title(f"{study.study_name}: trials")
    return save_figure(ax.figure, path)


def write_summary(spec: StudySpec, storage_url: str, out) -> list[Path]:
    out = Path(out)
    study, _ = open_study(spec, storage_url)  # refused unless it is the study of this command
    s = summary(study)
    written = [
        atomic_write_text(out / "summary.json", json.dumps(s, indent=1, default=str) + "\n"),
        atomic_write_text(out / "summary.md", _markdown(s)),
    ]
    if s["best"] is not None:
        preset = preset_record(
            spec.algorithm,
            {**spec.fixed["algo"], **s["best"]["overrides"]},
            spec.fixed["env"],
            study=s["study"],
            trial=s["best"]["number"],
            validation_score=s["best"]["score"],
            commit=s["commit"],
        )
        written.append(atomic_write_text(out / "preset.json", json.dumps(preset, indent=1) + "\n"))
        written.append(_plot(study, out / "trials.png"))
    return written
