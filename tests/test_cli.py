import csv
import io
import json
import shutil
import subprocess
import sys

import pytest

from mudpit.cli import main


def test_list_csv_has_the_required_columns(capsys):
    assert main(["scenarios", "list", "--set", "interp"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 96
    required = {
        "id",
        "set",
        "mu_base",
        "b_m",
        "a_m",
        "depth",
        "noise_seed",
        "difficulty",
        "tier",
        "interference",
    }
    assert required <= set(rows[0])


def test_list_json(capsys):
    assert main(["scenarios", "list", "--set", "extrap", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 90 and rows[0]["set"] == "extrap"


def test_show_writes_the_figures(tmp_path, capsys):
    assert main(["scenarios", "show", "extrap-mu0.68-b3.3-d0.50", "--out", str(tmp_path)]) == 0
    for name in ("extrap-mu0.68-b3.3-d0.50_adhesion.png", "extrap-mu0.68-b3.3-d0.50_pit.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_constraints_reports_both_readings(capsys):
    assert main(["scenarios", "constraints"]) == 0
    out = capsys.readouterr().out
    assert "d_max_geometric" in out and "d_max_printed_eq5" in out and "extrap" in out


def test_bad_input_is_a_clear_error_not_a_traceback(tmp_path, capsys):
    assert main(["scenarios", "show", "no-such-id", "--out", str(tmp_path)]) == 2
    assert "unknown scenario id" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["scenarios", "list", "--set", "test"])
    assert "invalid choice" in capsys.readouterr().err


def test_contradicting_reproduce_options_are_refused_before_any_work(tmp_path, capsys):
    for flags in (["--estimate", "--no-estimate"], ["--status", "--estimate"]):
        assert main(["reproduce", "--out", str(tmp_path / "full"), *flags]) == 2
        assert "not both" in capsys.readouterr().err
        assert not (tmp_path / "full").exists()


def test_help_and_usage_errors_answer_without_loading_jax():
    """--help, a sub-command's --help and a mistyped argument are answered from the parser alone: JAX,
    gymnax and Flax (seconds to import) are never loaded for them."""
    code = """
import contextlib, io, sys
from mudpit.cli import main
codes = []
for argv in (["--help"], ["evaluate", "--help"], ["view", "--help"], ["bench", "--steps", "-5"],
             ["view", "t.npz", "--camera", "nadir"], ["evaluate", "--set", "test"]):
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            main(argv)
        except SystemExit as exit:
            codes.append(exit.code)
print(codes, [m for m in ("jax", "gymnax", "flax") if m in sys.modules])
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["[0,", "0,", "0,", "2,", "2,", "2]", "[]"]


@pytest.mark.parametrize(
    "argv", [["bench", "--steps", "-5"], ["bench", "--steps", "0"], ["bench", "--train", "--iterations", "0"]]
)
def test_non_positive_counts_are_refused_before_any_work(argv, capsys):
    with pytest.raises(SystemExit) as exit:
        main(argv)
    assert exit.value.code == 2
    assert "must be a positive integer" in capsys.readouterr().err.splitlines()[-1]


def _only_error_line(capsys) -> str:
    """The one line a command prints for an expected failure (stdout stays empty)."""
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1, err
    return err


def test_output_paths_are_refused_before_any_work(tmp_path, capsys):
    """Each command with --out refuses an output it cannot write, with one line, before it computes
    (these arguments would each run for minutes) and without writing anything."""
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    under_a_file = str(a_file / "out")
    commands = [
        ["run", "--out", under_a_file],
        ["validate", "--out", under_a_file],
        ["rollout", "--policy", "heuristic", "--scenario", "train-mu0.70-b5.0-d0.16", "--out", under_a_file],
        ["calibrate", "--out", under_a_file],
        ["report", "--runs", str(tmp_path), "--out", under_a_file],
        ["reproduce", "--quick", "--out", under_a_file],
        ["scenarios", "show", "extrap-mu0.68-b3.3-d0.50", "--out", under_a_file],
        ["evaluate", "--set", "interp", "--out", str(tmp_path)],  # a directory where a file belongs
        ["evaluate", "--set", "interp", "--out", str(a_file / "res.json")],
        ["view", "t.npz", "--out", str(tmp_path)],
        ["view", "t.npz", "--video", str(a_file / "v.mp4")],
    ]
    for argv in commands:
        assert main(argv) == 2, argv
        assert "give a" in _only_error_line(capsys)
    assert [p.name for p in tmp_path.iterdir()] == ["a-file"] and a_file.read_text() == ""


def test_mudpit_debug_lets_the_traceback_through(tmp_path, monkeypatch, capsys):
    argv = ["evaluate", "--set", "interp", "--out", str(tmp_path)]
    assert main(argv) == 2
    expected = f"mudpit: error: output file {tmp_path} is a directory; give a file path\n"
    assert _only_error_line(capsys) == expected
    monkeypatch.setenv("MUDPIT_DEBUG", "1")
    with pytest.raises(ValueError, match="is a directory"):
        main(argv)


def test_evaluate_run_of_an_export_evaluates_that_export(tmp_path, monkeypatch, capsys):
    """`--run` accepts a `mudpit export` directory as well as a run; its one seed has no 95 % CI, and the
    table says so instead of printing an interval of zero width. (The evaluation itself is stubbed: the
    export's own is tested in test_exported.py; here what matters is what the command line evaluates.)"""
    from mudpit.experiments.evaluation import evaluate as evaluation
    from mudpit.experiments.evaluation import trained
    from mudpit.experiments.store.export import SHIPPED_POLICY

    export = tmp_path / "my-export"
    shutil.copytree(SHIPPED_POLICY, export)
    evaluated = []

    def evaluate_trained(env_params, policy, reps):
        """One seed's result in the form evaluate.result gives, its intervals without bounds."""
        evaluated.append(policy.path)
        one_seed = {"mean": 50.0, "std": None}
        return {
            "policy": "tampo/full",
            "set": "interp",
            "scenarios": [{}] * 2,
            "wall_s": 1.0,
            "per_seed": [{"seed": 0, "sr_pct": 50.0, "aet_s": 9.0, "acr": 12.0, "sr_by_tier_pct": {}}],
            "aggregate": {"sr_pct": one_seed, "aet_s": one_seed, "acr": one_seed, "sr_by_tier_pct": {}},
            "intervals": {"success": {"mean": [None, 0.5, None], "iqm": [None, 0.5, None]}},
        }

    monkeypatch.setattr(evaluation, "env_params_for", lambda scenarios, config: None)
    monkeypatch.setattr(trained, "evaluate_trained", evaluate_trained)
    assert main(["evaluate", "--run", str(export), "--set", "interp"]) == 0
    assert evaluated == [export]
    out = capsys.readouterr().out
    assert "success: mean 0.5, iqm 0.5 (95 % CI: n/a, 1 seed)" in out and "None" not in out

    assert main(["evaluate", "--run", str(tmp_path), "--set", "interp"]) == 2
    assert "not a `mudpit train` run directory" in _only_error_line(capsys) and evaluated == [export]


def test_bench_functions_refuse_runs_without_steps_or_envs():
    """The library entry points too: no throughput is reported for zero steps or an empty batch."""
    from mudpit.experiments.checks import bench

    for n_envs, steps in ((64, 0), (0, 50), (64, -5)):
        for measure in (bench.simulator_throughput, bench.environment_throughput):
            with pytest.raises(ValueError, match="must be positive"):
                measure(n_envs, steps)


def test_a_full_disk_is_named_as_one_with_its_path(monkeypatch, capsys):
    """Issue 36, 7: "cannot access: No space left on device; check the path and its permissions"."""
    import errno

    import mudpit.cli as cli

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device", "runs/x/episodes.npz")

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    monkeypatch.setattr(parser, "parse_args", lambda argv: type("A", (), {"func": staticmethod(full)})())
    assert cli.main(["scenarios", "list"]) == 2
    err = capsys.readouterr().err
    assert "cannot write runs/x/episodes.npz: the disk is full" in err and "permissions" not in err


def test_sigterm_is_treated_as_ctrl_c(monkeypatch, capsys):
    """Issue 36, 9: SIGTERM had no handler; it now stops a command as Ctrl-C does, in one line."""
    import os
    import signal

    import mudpit.cli as cli

    def killed(args):
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM did not stop the command")

    before = signal.getsignal(signal.SIGTERM)
    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    monkeypatch.setattr(parser, "parse_args", lambda argv: type("A", (), {"func": staticmethod(killed)})())
    assert cli.main(["scenarios", "list"]) == 2
    assert "interrupted; what was written is complete" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before  # restored for whatever runs the command


def test_a_failed_command_removes_the_out_folders_it_created_and_keeps_what_was_there(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "run"
    assert main(["train", "--algo", "tampo", "--seeds", "x", "--out", str(out)]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "kept").mkdir()
    assert main(["train", "--algo", "tampo", "--seeds", "x", "--out", str(tmp_path / "kept" / "run")]) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["kept"] and list((tmp_path / "kept").iterdir()) == []
