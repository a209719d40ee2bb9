"""The reproduction report on a tiny real run: its files, a self-contained page, Table 6 read from the
cached evaluations beside the paper's numbers with the open-loop reference rows, a rerun that evaluates
nothing again, "not run" rows, the paired table and the typical pits' replays; an exported seed of that
run reported as a one-seed run, with and without the training log it carries; a run with --set
overrides reported as a sensitivity run, not as TAMPO."""

import json
import re
import shutil

import numpy as np
import pytest

from mudpit.cli import main
from mudpit.experiments.report import (
    SET_TITLES,
    TYPICAL_FIGURES,
    document,
    evaluation_path,
    sections,
    verdicts,
    write_report,
)
from mudpit.experiments.report.runs import REFERENCES
from mudpit.experiments.store import checkpoint
from mudpit.experiments.store import export as export_files
from mudpit.experiments.training.export import export_policy
from mudpit.tables import PAPER_TABLE6

#: One test set, its first three pits: each set traces its own evaluation programs (tens of seconds).
REPS, LIMIT, SETS = 50, 3, ("extrap",)


@pytest.fixture(scope="module")
def runs_dir(tiny_run_dir, tmp_path_factory):
    """A runs folder holding tinyrun.py's run (seeds 3 and 1) as ``tampo``."""
    runs = tmp_path_factory.mktemp("runs")
    shutil.copytree(tiny_run_dir, runs / "tampo")
    (runs / "notes").mkdir()  # a directory without a checkpoint is not a run
    return runs


@pytest.fixture(scope="module")
def report(runs_dir, tmp_path_factory):
    """(out dir, report.md, the first call's log, every cached file's mtime after it)."""
    out = tmp_path_factory.mktemp("report")
    path = write_report(runs_dir, out, reps=REPS, progress=False, sets=SETS, scenario_limit=LIMIT)
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "eval").glob("*.json")}
    return out, path, mtimes


def test_files_and_a_self_contained_page(report):
    out, path, mtimes = report
    assert path == out / "report.md" and path.is_file()
    names = {p.name for p in mtimes}
    for set_name in SETS:
        assert {f"{name}.{set_name}.json" for name in ("tampo", *REFERENCES)} <= names
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "fig14_training.png" in figures and "fig17_tiers.png" in figures
    assert {f"fig{n}_{pit}_path3d.png" for pit, n in TYPICAL_FIGURES.items()} <= set(figures)
    page = (out / "report.html").read_text()
    sources = re.findall(r'src="([^"]*)"', page)
    assert len(sources) == len(figures) and all(s.startswith("data:image/png;base64,") for s in sources)
    assert "<link" not in page and 'src="http' not in page  # nothing outside the page is needed
    replays = re.findall(r'href="([^"]*)"', page)  # but it links the typical pits' replay pages
    assert replays == [f"typical/{pit}.html" for pit in TYPICAL_FIGURES]
    for replay in replays:
        assert "<canvas" in (out / replay).read_text() or "three" in (out / replay).read_text()
    markdown = path.read_text()
    assert all(f"](figures/{name})" in markdown for name in figures)
    assert all(f"]({replay})" in markdown for replay in replays)
    assert "SUBSET: the first 3 pits" in markdown  # a subset report says so


def table6_rows(markdown: str, set_title: str) -> dict[str, list[str]]:
    """{'algorithm/run': cells} of one set's Table 6."""
    section = (
        markdown.split("## Table 6")[1].split("\n## ")[0].split(f"### {set_title} set")[1].split("###")[0]
    )
    rows = [
        [c.strip() for c in line.strip("|").split(" | ")] for line in section.splitlines() if line[:2] == "| "
    ]
    return {f"{row[0]}/{row[1]}": row for row in rows[1:]}


def test_table6_reads_the_cached_evaluations_beside_the_paper(report):
    out, path, _ = report
    for set_name in SETS:
        rows = table6_rows(path.read_text(), SET_TITLES[set_name])
        tampo = rows["TAMPO/tampo"]
        cached = json.loads((out / "eval" / f"tampo.{set_name}.json").read_text())
        assert len(cached["scenarios"]) == LIMIT and cached["seeds"] == [3, 1] and tampo[2] == "2"
        sr, aet, acr = (cached["aggregate"][k] for k in ("sr_pct", "aet_s", "acr"))
        assert tampo[3] == f"{sr['mean']:.2f} ± {sr['std']:.2f}"
        assert tampo[5] == document.pm(aet) and tampo[7] == f"{acr['mean']:.1f} ± {acr['std']:.1f}"
        paper = PAPER_TABLE6["TAMPO", set_name]
        assert tampo[4] == f"{paper.sr_pct:.2f} ± {paper.sr_std:.2f}" and tampo[8] == f"{paper.acr:.2f}"
        # the algorithms and ablations that were not trained read "not run", beside the paper's numbers
        for label in ("SAC", "PPO", "DDPG"):
            row = rows[f"{label}/not run"]
            paper = PAPER_TABLE6[label, set_name]
            assert row[3] == row[5] == "not run" and row[6] == f"{paper.aet_s:.2f} ± {paper.aet_std:.2f}"
        assert rows["TAMPO no-terrain/not run"][3] == "not run"
        for name in REFERENCES:  # the heuristic, the ceiling and the open-loop manoeuvres
            reference = json.loads((out / "eval" / f"{name}.{set_name}.json").read_text())
            assert rows[f"{name}/(reference)"][3] == document.pm(reference["aggregate"]["sr_pct"])
        straight = json.loads((out / "eval" / f"straight.{set_name}.json").read_text())
        assert straight["policy"] == "straight" and straight["seeds"] == [0]


def test_verdict_is_honest_about_missing_runs(report):
    verdicts = report[1].read_text().split("## Verdict")[1]
    assert "| TAMPO > SAC in S.R. on extrap | P = - | inconclusive (not run) |" in verdicts
    assert (
        "| ordering TAMPO > SAC > PPO > DDPG on extrap | every link above | inconclusive (not run) |"
        in verdicts
    )
    assert (
        "| TAMPO no-progress has a lower S.R. than full TAMPO on extrap | P(full > variant) = - |" in verdicts
    )
    assert "| TAMPO > DDPG in late-phase mean R_TAE | 0.00 vs -; P = - | inconclusive (not run) |" in verdicts
    assert "| TAMPO > PPO in the hard tercile (extrap) | P = - | inconclusive (not run) |" in verdicts
    markdown = report[1].read_text()
    paired = markdown.split("## TAMPO against each baseline and each ablation")[1].split("\n## ")[0]
    for label in ("SAC", "PPO", "DDPG", "TAMPO no-terrain"):
        assert f"| {label} | extrap | - | - | not run |" in paired
    assert "## Sensitivity" not in markdown  # no run with overrides


def test_a_rerun_reuses_every_cached_evaluation(report, runs_dir, capsys):
    out, _, mtimes = report
    argv = ["report", "--runs", str(runs_dir), "--out", str(out), "--reps", str(REPS)]
    assert main([*argv, "--sets", *SETS, "--scenario-limit", str(LIMIT)]) == 0
    assert "evaluated in" not in capsys.readouterr().err  # every evaluation came from the cache
    assert {p: p.stat().st_mtime_ns for p in (out / "eval").glob("*.json")} == mtimes


def test_a_changed_checkpoint_is_evaluated_again_and_a_foreign_world_refused(report, runs_dir, tmp_path):
    """Its cached evaluations are not reused (the checkpoint's identity changed), so the evaluation runs
    and refuses the run, naming it."""
    out, _, _ = report
    runs = tmp_path / "runs"
    shutil.copytree(runs_dir / "tampo", runs / "tampo")
    target = tmp_path / "out"
    shutil.copytree(out / "eval", target / "eval")
    meta = json.loads((runs / "tampo" / checkpoint.METADATA).read_text())
    meta["run"]["world"]["moduli_scale"] = 0.8  # trained in another world (hash made to match)
    meta["config_hash"] = checkpoint.config_hash(meta["run"])
    checkpoint.write_metadata(runs / "tampo", meta)
    with pytest.raises(checkpoint.CheckpointError, match=r"run tampo: .*world with other vehicle knobs"):
        write_report(runs, target, reps=REPS, progress=False, sets=SETS, scenario_limit=LIMIT)


def test_bad_arguments_are_refused(runs_dir, tmp_path):
    with pytest.raises(ValueError, match="not a directory"):
        write_report(tmp_path / "absent", tmp_path / "out", progress=False)
    with pytest.raises(ValueError, match="sets must be"):
        write_report(runs_dir, tmp_path / "out", sets=("train",), progress=False)
    with pytest.raises(ValueError, match="reps"):
        write_report(runs_dir, tmp_path / "out", reps=0, progress=False)
    shutil.copytree(runs_dir / "tampo", tmp_path / "runs" / "ceiling")
    with pytest.raises(ValueError, match="named like a reference controller"):
        write_report(tmp_path / "runs", tmp_path / "out", progress=False)


def test_verdict_rule():
    assert verdicts.verdict_of([0.6, 0.7, 0.8], 5, 0.5) == "supported"
    assert verdicts.verdict_of([0.2, 0.3, 0.45], 5, 0.5) == "not supported"
    assert verdicts.verdict_of([0.4, 0.55, 0.7], 5, 0.5) == "inconclusive"
    assert verdicts.verdict_of([0.6, 0.7, 0.8], 1, 0.5) == "inconclusive (1 seed)"
    assert verdicts.verdict_of(None, 0, 0.5) == "inconclusive (not run)"
    assert verdicts.gap_verdict([5.0, 10.0, 15.0], 5, 9.37) == "supported"
    assert verdicts.gap_verdict([-2.0, 4.0, 8.0], 5, 9.37) == "not supported"
    assert verdicts.gap_verdict([-2.0, 4.0, 12.0], 5, 9.37) == "inconclusive"
    assert verdicts.chain_verdict(["supported", "supported"]) == "supported"
    assert verdicts.chain_verdict(["supported", "inconclusive (1 seed)", "not supported"]) == "not supported"
    assert verdicts.chain_verdict(["supported", "inconclusive (1 seed)"]) == "inconclusive (1 seed)"


def _success_result(success) -> dict:
    """A result of (seeds, pits) successes on pits p0, p1, ... of depth 1 m."""
    success = np.asarray(success, bool)
    ids = [f"p{j}" for j in range(success.shape[1])]
    episodes = [
        {"seed": i, "scenario": sid, "success": bool(success[i, j]), "peak_climb_m": 0.0, "return": 0.0}
        for i in range(success.shape[0])
        for j, sid in enumerate(ids)
    ]
    return {
        "seeds": list(range(success.shape[0])),
        "scenarios": [{"id": i, "depth": 1.0} for i in ids],
        "episodes": episodes,
    }


def test_sr_gap_is_the_difference_of_success_rates():
    from mudpit.experiments.evaluation.statistics import mean_difference

    result = _success_result
    rng = np.random.default_rng(0)
    a, b = rng.random((3, 8)) < 0.8, rng.random((3, 8)) < 0.3
    lo, gap, hi = mean_difference(result(a), result(b), "success", reps=REPS)
    assert gap == pytest.approx(a.mean() - b.mean()) and lo <= gap <= hi
    assert mean_difference(result(a), result(a), "success", reps=REPS)[1] == 0.0
    with pytest.raises(ValueError, match="same scenarios"):
        mean_difference(result(a), result(b[:, :4]), "success", reps=REPS)


def test_training_curves_and_late_phase_on_a_known_log():
    # two seeds, 10 episodes each over 1,000 steps; the late phase is the episodes past step 800
    log = {
        "seed": [0] * 10 + [1] * 10,
        "env_steps": list(range(100, 1001, 100)) * 2,
        "success": [0] * 5 + [1] * 5 + [0] * 10,
        "episode_return": list(range(10)) * 2,
        "r_tae": [0.0] * 8 + [2.0, 4.0] + [0.0] * 8 + [1.0, 1.0],
    }
    log = {k: np.asarray(v) for k, v in log.items()}
    late = sections.late_phase_r_tae(log, 1000)
    assert late["per_seed"] == [3.0, 1.0] and late["mean"] == 2.0 and late["n"] == 2
    curves = sections.binned_curves(log, 1000, bins=2)
    assert curves["success"].tolist() == [[0.0, 1.0], [0.0, 0.0]]
    assert curves["return"].tolist() == [[2.0, 7.0], [2.0, 7.0]]


# ---- an exported policy as a run ---------------------------------------------------------------------------

EXPORT_COMMAND = "mudpit train --algo tampo --seeds 3,1 (tiny test config)"


@pytest.fixture(scope="module")
def exports(runs_dir, report, tmp_path_factory):
    """A folder holding seed 3 of the tiny run exported, and an out dir seeded with the first report's
    reference evaluations (same MDP and pits), so that only the export is evaluated."""
    folder = tmp_path_factory.mktemp("exports")
    export_policy(runs_dir / "tampo", [3], folder / "tampo-seed3", command=EXPORT_COMMAND, commit="abc123")
    seeded = tmp_path_factory.mktemp("seeded")
    for name in REFERENCES:
        for set_name in SETS:
            path = evaluation_path(seeded, name, set_name)
            path.parent.mkdir(exist_ok=True)
            shutil.copy(evaluation_path(report[0], name, set_name), path)
    return folder, seeded


def _report_of(runs, seeded, out, **kwargs):
    shutil.copytree(seeded, out)
    return write_report(runs, out, reps=REPS, progress=False, sets=SETS, scenario_limit=LIMIT, **kwargs)


def test_an_export_is_reported_as_a_one_seed_run_with_its_training_curve(exports, report, runs_dir, tmp_path):
    folder, seeded = exports
    path = _report_of(folder, seeded, tmp_path / "out")
    markdown = path.read_text()
    row = table6_rows(markdown, SET_TITLES["extrap"])["TAMPO/tampo-seed3"]
    res = json.loads(evaluation_path(tmp_path / "out", "tampo-seed3", "extrap").read_text())
    assert row[2] == "1" and res["seeds"] == [3] and row[3] == document.pm(res["aggregate"]["sr_pct"])
    # the export's episodes are the run's seed-3 episodes: the same outcomes, and float32 figures equal
    # to rounding (XLA may vectorise a one-seed batch differently from a five-seed one; docs/design.md,
    # "Deterministic")
    run = json.loads(evaluation_path(report[0], "tampo", "extrap").read_text())
    alone, batched = res["episodes"], [e for e in run["episodes"] if e["seed"] == 3]
    assert [(e["scenario"], e["success"]) for e in alone] == [(e["scenario"], e["success"]) for e in batched]
    for a, b in zip(_flat_rows(alone), _flat_rows(batched), strict=True):
        assert a.keys() == b.keys()
        for key, value in b.items():
            close = isinstance(value, float) and not isinstance(value, bool)
            assert a[key] == (pytest.approx(value, rel=1e-4, abs=1e-5) if close else value), key
    assert (tmp_path / "out" / "figures" / "fig14_training.png").is_file()
    with np.load(runs_dir / "tampo" / "episodes.npz") as log:
        seed3_episodes = int(np.sum(log["seed"] == 3))
    training = markdown.split("## Training curves")[1].split("\n## ")[0]
    assert "| TAMPO | tampo-seed3 | 1 |" in training and f"| {seed3_episodes:,} |" in training
    assert f"export of seed 3 of `{EXPORT_COMMAND}` (commit abc123)" in markdown
    assert "not in the export" not in markdown and "LEFT OUT" not in markdown
    mtimes = {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "eval").glob("*.json")}
    write_report(folder, tmp_path / "out", reps=REPS, progress=False, sets=SETS, scenario_limit=LIMIT)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "eval").glob("*.json")} == mtimes  # reused


def _flat_rows(rows: list[dict]) -> list[dict]:
    return [_flat(row) for row in rows]


def _flat(row: dict, prefix: str = "") -> dict:
    """An episode row with its nested dicts (dwell per zone) flattened."""
    flat = {}
    for key, value in row.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


def _old_style(export, target):
    """``export`` as written before exports carried their training log."""
    shutil.copytree(export, target)
    (target / export_files.LOG_FILE).unlink()
    payload = json.loads((target / export_files.DESCRIPTION_FILE).read_text())
    del payload["log_bytes"], payload["log_sha256"]
    payload[export_files.DESCRIPTION_HASH] = export_files.description_sha256(
        payload
    )  # a consistent description without a log
    (target / export_files.DESCRIPTION_FILE).write_text(json.dumps(payload))
    return target


def test_an_export_without_a_log_still_evaluates_and_the_report_says_its_curve_is_missing(exports, tmp_path):
    folder, seeded = exports
    old = _old_style(folder / "tampo-seed3", tmp_path / "runs" / "old")
    assert export_files.read_training_log(old) is None
    path = _report_of(tmp_path / "runs", seeded, tmp_path / "out", ceiling=False)
    markdown = path.read_text()
    assert "the training curve of old is not in the export" in markdown
    assert not (tmp_path / "out" / "figures" / "fig14_training.png").exists()
    res = json.loads(evaluation_path(tmp_path / "out", "old", "extrap").read_text())
    rows = table6_rows(markdown, SET_TITLES["extrap"])
    assert rows["TAMPO/old"][3] == document.pm(res["aggregate"]["sr_pct"]) and res["seeds"] == [3]
    # without the ceiling: no ceiling row, and the report says it was left out
    assert "ceiling/(reference)" not in rows and "heuristic/(reference)" in rows
    assert "The ceiling and the open-loop references are LEFT OUT of this report" in markdown
    assert "straight/(reference)" not in rows
    assert "| TAMPO > SAC in late-phase mean R_TAE | - vs -; P = - | inconclusive (not run) |" in markdown


def test_a_tampered_training_log_is_refused_by_name(exports, tmp_path):
    folder, seeded = exports
    tampered = tmp_path / "runs" / "tampered"
    shutil.copytree(folder / "tampo-seed3", tampered)
    log = bytearray((tampered / export_files.LOG_FILE).read_bytes())
    log[len(log) // 2] ^= 0xFF
    (tampered / export_files.LOG_FILE).write_bytes(bytes(log))
    with pytest.raises(
        export_files.ExportError, match=r"exported log .*episodes.npz is truncated or corrupt"
    ):
        export_files.read_training_log(tampered)
    with pytest.raises(
        export_files.ExportError, match=r"run tampered: exported log .*episodes.npz is truncated"
    ):
        _report_of(tmp_path / "runs", seeded, tmp_path / "out")


# ---- a sensitivity run -------------------------------------------------------------------------------------


def _with_override(export, target, **config):
    """``export`` re-described as a run trained with ``--set`` overrides of its algorithm config (the
    actor is the same: these tests read the report's bookkeeping, not what the override would learn)."""
    shutil.copytree(export, target)
    payload = json.loads((target / export_files.DESCRIPTION_FILE).read_text())
    payload["run"]["config"] |= config
    payload[export_files.DESCRIPTION_HASH] = export_files.description_sha256(payload)
    (target / export_files.DESCRIPTION_FILE).write_text(json.dumps(payload))
    return target


def test_a_run_with_overrides_is_a_sensitivity_run_not_tampo(exports, tmp_path):
    folder, seeded = exports
    runs = tmp_path / "runs"
    shutil.copytree(folder / "tampo-seed3", runs / "tampo-seed3")
    _with_override(folder / "tampo-seed3", runs / "tampo-alpha0", alpha_0=0.05)
    markdown = _report_of(runs, seeded, tmp_path / "out").read_text()
    rows = table6_rows(markdown, SET_TITLES["extrap"])
    assert "TAMPO/tampo-seed3" in rows and not any("tampo-alpha0" in key for key in rows)
    sensitivity = markdown.split("## Sensitivity")[1].split("\n## ")[0]
    assert "| tampo-seed3 | the report's run | 1 | extrap |" in sensitivity
    assert "| tampo-alpha0 | --set alpha_0=0.05 | 1 | extrap |" in sensitivity
    assert "| TAMPO's rank on extrap holds across its sensitivity runs (ours, not the paper's) |" in markdown


def _result(sr_pct: float) -> dict:
    return {"aggregate": {"sr_pct": {"mean": sr_pct}}}


class Named:
    """The little of a report Run that the sections read: its name, what it trained and its overrides."""

    def __init__(self, name, algorithm="tampo", variant="full", overrides=None):
        self.name, self._overrides = name, overrides or {}
        self.trained = type("T", (), {"algorithm": algorithm, "variant": variant})()

    def overrides(self):
        return self._overrides


def test_against_the_ceiling_counts_pits_by_the_majority_of_seeds(tmp_path):
    """A pit is a policy's when more than half its seeds escape it; the ceiling's when it escapes it."""
    results = {
        ("ceiling", "interp"): _success_result([[1, 1, 0, 0]]),
        ("tampo", "interp"): _success_result([[1, 1, 1, 0], [1, 0, 1, 0], [0, 0, 1, 1]]),
        ("heuristic", "interp"): _success_result([[0, 1, 0, 0]]),
    }
    chosen = {("tampo", "full"): Named("tampo")}
    doc = document.Document(tmp_path)
    sections.against_ceiling_section(doc, chosen, [], results, ("interp",), ("heuristic", "ceiling"))
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in doc.markdown().splitlines()]
    rows = {c[0]: c[2:] for c in cells if len(c) == 6 and c[1] == "interp"}
    # TAMPO: p0 by two seeds of three, p1 by one (not its), p2 by all three (beyond the ceiling), p3 by one
    assert rows["TAMPO"] == ["3", "1 of 2", "1 (p2)", "1"]
    assert rows["heuristic"] == ["1", "1 of 2", "0", "1"]
    doc = document.Document(tmp_path)
    sections.against_ceiling_section(doc, chosen, [], results, ("interp",), ("heuristic",))
    assert doc.markdown() == document.Document(tmp_path).markdown()  # no ceiling, no section


def test_tampo_rank_counts_the_baselines_that_beat_it_and_a_changed_rank_is_reported():
    chosen = {("tampo", "full"): Named("tampo")} | {(a, "full"): Named(a, a) for a in ("sac", "ppo", "ddpg")}
    results = {(n, "interp"): _result(v) for n, v in {"tampo": 50.0, "sac": 60.0, "ppo": 40.0, "ddpg": 55.0,
                                                       "low": 30.0, "high": 70.0}.items()}  # fmt: skip
    assert verdicts.tampo_rank(50.0, results, chosen, "interp") == 3
    assert verdicts.tampo_rank(60.0, results, chosen, "interp") == 1  # a tie with SAC does not lose
    sensitive = [Named("low", overrides={"alpha_0": 0.05}), Named("high", overrides={"clip_eps": 0.3})]
    (claim,) = sections.rank_claims(sensitive, chosen, results, ("interp",))
    assert claim[1] == "the report's run: 3; --set alpha_0=0.05: 4; --set clip_eps=0.3: 1"
    assert claim[2] == "changes"
    same = [Named("same", overrides={"alpha_0": 0.8})]
    (claim,) = sections.rank_claims(same, chosen, results | {("same", "interp"): _result(52.0)}, ("interp",))
    assert claim[2] == "holds"


def test_beyond_the_straight_climb_splits_the_pits_by_what_the_straight_climb_escapes(tmp_path):
    """A policy that escapes only the straight climb's pits reads 0 % beyond them; one seed's escape of
    another pit counts once, at its share of the seeds."""
    straight = _success_result([[1, 1, 0, 0]])
    tampo = _success_result([[1, 0, 0, 0], [1, 1, 0, 0]])  # drives straight, no better
    ddpg = _success_result([[1, 1, 1, 0], [1, 1, 0, 0]])  # seed 0 escapes p2 as well
    results = {("straight", "interp"): straight, ("tampo", "interp"): tampo, ("ddpg", "interp"): ddpg,
               ("heuristic", "interp"): _success_result([[1, 1, 1, 1]])}  # fmt: skip
    results["tampo-alpha", "interp"] = ddpg  # a sensitivity run is a row, labelled by its overrides
    chosen = {("tampo", "full"): Named("tampo"), ("ddpg", "full"): Named("ddpg", "ddpg")}
    sensitive = [Named("tampo-alpha", overrides={"alpha_0": 0.8})]
    doc = document.Document(tmp_path)
    sections.beyond_straight_section(
        doc, chosen, sensitive, results, ("interp",), ("heuristic", "straight"), REPS
    )
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in doc.markdown().splitlines()]
    rows = {c[0]: c[2:] for c in cells if len(c) == 6 and c[1] == "interp"}
    assert rows["TAMPO"] == ["2", "75.0", "0.0 [0.0, 0.0]", "0 of 2"]
    assert rows["TAMPO --set alpha_0=0.8"] == rows["DDPG"]
    assert rows["DDPG"][:2] == ["2", "100.0"] and rows["DDPG"][3] == "1 of 2"
    assert rows["DDPG"][2].startswith("25.0 [")
    assert rows["heuristic"] == ["1", "100.0", "100.0 (no CI, one seed)", "2 of 2"]
    doc = document.Document(tmp_path)
    sections.beyond_straight_section(doc, chosen, sensitive, results, ("interp",), ("heuristic",), REPS)
    assert doc.markdown() == document.Document(tmp_path).markdown()  # no straight climb, no section
