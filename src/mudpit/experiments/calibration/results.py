"""The fit's files: fit.json, the residual and boundary tables, the figures and the Markdown summary."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from mudpit.experiments.calibration.fit import ceiling_table, fit_figures, planner_budget_check, success_rates
from mudpit.experiments.calibration.knobs import KNOBS, knob_values
from mudpit.experiments.store.files import atomic_write_text, save_figure
from mudpit.tables import PAPER_TYPICAL, paper_boundaries
from mudpit.terrain.scenarios import TYPICAL_SCENARIOS, scenario_set
from mudpit.text import number
from mudpit.vehicle.params import VehicleParams

#: The open-loop steering oscillation the acceptance bounds (amplitude 0.6, period 2 s, full throttle):
#: a member of the manoeuvre family, so its S.R. comes out of the confirmation's rollout.
OPEN_LOOP_OSCILLATION = "osc-1.0-0.6/2s"

# ---- writing the report -----------------------------------------------------------------------------------


def _csv(rows: Sequence[Mapping], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def plot_climb(figures: Mapping, b_m: float, path, title: str):
    """Peak climb height against depth per mu_base, paper vs ours, for one b_m (Figs. 33/35 style)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.6, 3.8))
    ax = fig.add_subplot()
    colours = {0.37: "tab:red", 0.52: "tab:orange", 0.68: "tab:green"}
    for mu, colour in colours.items():
        cells = [c for c in figures["cells"] if c["b_m"] == b_m and c["mu_base"] == mu]
        d = [c["depth"] for c in cells]
        ax.plot(
            d, [c["paper_climb_m"] for c in cells], "o--", color=colour, ms=4, lw=1, label=f"paper mu {mu}"
        )
        ax.plot(
            d, [c["ours_climb_m"] for c in cells], "s-", color=colour, ms=3, lw=1.6, label=f"ours mu {mu}"
        )
    ax.plot([0, 1.0], [0, 1.0], color="0.6", lw=0.8, ls=":", label="climb = depth (escaped)")
    ax.set_xlabel("pit depth d (m)")
    ax.set_ylabel("peak climb height (m)")
    ax.set_title(f"b_m {b_m} m: {title}", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return save_figure(fig, path, dpi=90)


def plot_straight_map(rows: Mapping[str, Mapping[str, dict]], path, title: str):
    """Straight full-throttle climb outcome over the interpolation and extrapolation sets."""
    from matplotlib.figure import Figure

    scen = {s.id: s for name in ("interp", "extrap") for s in scenario_set(name)}
    bms = sorted({scen[sid].b_m for sid in rows})
    fig = Figure(figsize=(2.6 * len(bms), 2.8))
    axes = fig.subplots(1, len(bms), sharey=True, squeeze=False)[0]
    for ax, b in zip(axes, bms, strict=True):
        for sid, per in rows.items():
            sc = scen[sid]
            if sc.b_m != b:
                continue
            ok = per["straight-1.0"]["escaped"]
            ax.scatter(
                sc.mu_base, sc.depth, s=18, marker="o" if ok else "x", color="tab:green" if ok else "tab:red"
            )
        for (bb, mu), d in paper_boundaries().items():
            if bb == b:
                ax.scatter(mu, d, s=60, facecolors="none", edgecolors="k", lw=1.0)
        ax.set_title(f"b_m {b} m", fontsize=8)
        ax.set_xlabel("mu_base")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("depth (m)")
    fig.suptitle(f"{title}  (o escaped, x not; black rings: the paper's deepest escape)", fontsize=8)
    return save_figure(fig, path, dpi=90)


def write_results(
    out, records: Sequence[dict], rows: Mapping[str, Mapping[str, dict]], base: VehicleParams
) -> dict:
    """Write fit.json, residuals.csv, boundaries.csv and the figures for the best trial; return fit.json."""
    out = Path(out)
    best = min(records, key=lambda r: r["loss"])
    ceiling = ceiling_table(rows)
    figures = fit_figures(ceiling)
    sets = {"interp", "extrap"}
    have_sets = all(any(sid.startswith(n + "-") for sid in rows) for n in sets)
    controllers = sorted({c for per in rows.values() for c in per})
    fit_json = {
        "knobs": [
            {
                "path": k.path,
                "fitted": best["values"][k.path],
                "literature": knob_values(base)[k.path],
                "range": [k.low, k.high],
                "unit": k.unit,
                "reason": k.reason,
            }
            for k in KNOBS
        ],
        "start_pose": best["start_pose"],
        "trials": len(records),
        "best_loss_per_start_pose": {
            pose: round(min(r["loss"] for r in records if r["start_pose"] == pose), 4)
            for pose in dict.fromkeys(r["start_pose"] for r in records)
        },
        "loss_history": [round(r["loss"], 4) for r in records],
        "fit_loss_best": round(best["loss"], 4),
        "ceiling_rms_m": figures["rms_m"],
        "boundaries": figures["boundaries"],
        "boundaries_within_one_step": all(abs(b["steps"]) <= 1 for b in figures["boundaries"]),
        "controllers": controllers,
    }
    if have_sets:
        fit_json["success_rate_pct"] = {
            "straight-1.0": success_rates(rows, "straight-1.0"),
            **{
                name: success_rates(rows, name) if name in controllers else None
                for name in (OPEN_LOOP_OSCILLATION, "heuristic")
            },
            "ceiling": success_rates(rows, None),
        }
    if any("planner" in per for per in rows.values()):
        fit_json["planner_budget"] = planner_budget_check(rows)
    typical = {name: ceiling[sid] for name, sid in TYPICAL_SCENARIOS.items() if sid in ceiling}
    fit_json["typical_pits"] = {
        name: {**outcome, "paper_tampo": vars(PAPER_TYPICAL[(name, "TAMPO")])}
        for name, outcome in typical.items()
    }
    atomic_write_text(out / "fit.json", json.dumps(fit_json, indent=2))
    atomic_write_text(
        out / "residuals.csv",
        _csv(
            [{**c, "by": ceiling[c["id"]]["by"]} for c in figures["cells"]],
            ["id", "b_m", "mu_base", "depth", "paper_climb_m", "ours_climb_m", "error_m", "by"],
        ),
    )
    atomic_write_text(
        out / "boundaries.csv", _csv(figures["boundaries"], ["b_m", "mu_base", "paper_m", "ours_m", "steps"])
    )
    atomic_write_text(out / "outcomes.json", json.dumps(rows))
    atomic_write_text(out / "report.md", markdown_report(fit_json, figures, ceiling))
    title = f"ceiling at the fitted point, RMS {figures['rms_m']:.3f} m"
    for b in sorted({c["b_m"] for c in figures["cells"]}):
        plot_climb(figures, b, out / f"climb_b{b}.png", title)
    if have_sets:
        plot_straight_map(
            {sid: per for sid, per in rows.items() if sid.split("-")[0] in sets},
            out / "straight_climb_map.png",
            "straight full-throttle climb at the fitted point",
        )
    return fit_json


def markdown_report(fit_json: Mapping, figures: Mapping, ceiling: Mapping[str, dict]) -> str:
    """The fit tables as Markdown: knobs beside their ranges, boundaries, every cell, the S.R. table."""
    lines = ["| knob | fitted | literature | range | unit |", "|---|---|---|---|---|"]
    for k in fit_json["knobs"]:
        lit = "static-load split" if k["literature"] is None else k["literature"]
        lines.append(
            f"| `{k['path']}` | {k['fitted']:.4g} | {lit} | {k['range'][0]}-{k['range'][1]} | {k['unit']} |"
        )
    per_pose = ", ".join(f"{p} {loss:.3f}" for p, loss in fit_json["best_loss_per_start_pose"].items())
    lines += ["", f"Start pose: `{fit_json['start_pose']}` (best fit loss per start pose: {per_pose})."]
    lines += ["", f"Climb-height RMS of the ceiling over the cells: **{figures['rms_m']:.3f} m**.", ""]
    lines += ["| b_m | mu_base | paper deepest escape (m) | ours (m) | steps |", "|---|---|---|---|---|"]
    for b in figures["boundaries"]:
        lines.append(
            f"| {b['b_m']} | {b['mu_base']} | {b['paper_m']:.2f} | {number(b['ours_m'], '.2f')} "
            f"| {b['steps']:+d} |"
        )
    lines += [
        "",
        "| cell | paper climb (m) | ours (m) | error (m) | best controller |",
        "|---|---|---|---|---|",
    ]
    for c in figures["cells"]:
        by = ceiling[c["id"]]["by"]
        lines.append(
            f"| {c['id']} | {c['paper_climb_m']:.3f} | {c['ours_climb_m']:.3f} | {c['error_m']:+.3f} | {by} |"
        )
    if "success_rate_pct" in fit_json:
        lines += ["", "| controller | S.R. interp (%) | S.R. extrap (%) |", "|---|---|---|"]
        for name, sr in fit_json["success_rate_pct"].items():
            if sr is not None:
                lines.append(f"| {name} | {sr['interp']:.1f} | {sr['extrap']:.1f} |")
    return "\n".join(lines) + "\n"
