"""The ``mudpit`` command line: one entry point, one sub-command per capability."""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
from pathlib import Path

from mudpit.cli.calibration import add_calibrate
from mudpit.cli.evaluation import add_evaluate, add_report, add_rollout, add_run, add_view
from mudpit.cli.scenarios import add_scenarios
from mudpit.cli.simulator import add_bench, add_validate
from mudpit.cli.training import add_export, add_reproduce, add_train
from mudpit.cli.tuning import add_tune


def build_parser() -> argparse.ArgumentParser:
    """Every command's parser, each defined beside its handler; parsing imports no JAX."""
    parser = argparse.ArgumentParser(prog="mudpit", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    add_run(sub)
    add_scenarios(sub)
    add_validate(sub)
    add_bench(sub)
    add_train(sub)
    add_rollout(sub)
    add_view(sub)
    add_calibrate(sub)
    add_evaluate(sub)
    add_report(sub)
    add_reproduce(sub)
    add_export(sub)
    add_tune(sub)
    return parser


def expose_cpu_cores() -> None:
    """Show every CPU core to JAX as its own device, before JAX starts.

    XLA runs one device's program on one core; with the cores as devices the benchmarks (and anything
    else that splits a batch with ``pmap``) use the whole machine. Only the CPU platform reads this
    flag, so a GPU run is unchanged; a flag the user set already wins."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={cores}".strip()


def keep_compiled_programs() -> None:
    """Let JAX keep compiled programs on disk between runs (its persistent compilation cache), so a
    second ``mudpit`` command skips most compiles: ``$MUDPIT_JAX_CACHE``, else ``~/.cache/mudpit/jax``.
    Set through JAX's own environment variable, which a user's setting wins over and which child
    processes (Ray workers) inherit."""
    if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
        default = Path.home() / ".cache" / "mudpit" / "jax"
        os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ.get("MUDPIT_JAX_CACHE") or str(default)


#: Exit status of every expected failure (bad input, unreadable or unwritable path, corrupt file,
#: missing optional dependency, interrupted run), as argparse uses for a usage error.
EXIT_EXPECTED_FAILURE = 2


def _expected_failure_message(err: BaseException) -> str:
    """One line naming the problem and the fix, for the failures a user can meet and act on."""
    if isinstance(err, KeyboardInterrupt):
        return "interrupted; what was written is complete, and the same command resumes a run or a report"
    if isinstance(err, ModuleNotFoundError):
        return f"{err}: this needs an optional dependency; pip install it (README, Install)"
    if isinstance(err, OSError):
        where = f" {err.filename}" if err.filename else ""
        if err.errno in (errno.ENOSPC, errno.EDQUOT):
            return (
                f"cannot write{where}: the disk is full ({err.strerror}); free some space or write elsewhere"
            )
        return f"cannot access{where}: {err.strerror or err}; check the path and its permissions"
    return str(err)


def main(argv: list[str] | None = None) -> int:
    """Parse, run the command, and turn every expected failure into one line on stderr and exit status
    2; ``MUDPIT_DEBUG=1`` lets the traceback through instead."""
    import zipfile

    expose_cpu_cores()
    keep_compiled_programs()
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # mudpit tune --jobs restarts itself with it
    previous = _interrupt_on_sigterm()
    created = _missing_out_folders(getattr(args, "out", None))
    try:
        return args.func(args)
    except (ValueError, OSError, ImportError, zipfile.BadZipFile, KeyboardInterrupt) as err:
        if os.environ.get("MUDPIT_DEBUG", "") not in ("", "0"):
            raise
        _remove_if_empty(created)
        message = _expected_failure_message(err)
        print(f"mudpit: error: {message}", file=sys.stderr)
        return EXIT_EXPECTED_FAILURE
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _missing_out_folders(out) -> list[Path]:
    """The folders of ``--out`` that do not exist yet (``--out`` first, then its missing parents): a
    command that fails removes those it created and left empty."""
    if not isinstance(out, str | os.PathLike):
        return []
    missing, path = [], Path(out).absolute()
    while not path.exists() and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


def _remove_if_empty(folders: list[Path]) -> None:
    for folder in folders:  # deepest first
        if not folder.is_dir():  # never made (or --out names a file)
            continue
        try:
            folder.rmdir()
        except OSError:  # something was written into it
            return


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _interrupt_on_sigterm():
    """Treat SIGTERM (``kill``, a batch system's end of a job) as Ctrl-C: the command stops where a
    Ctrl-C stops it, between atomic writes, and says so in one line. Returns the handler it replaced,
    None where it cannot be set (not the main thread)."""
    try:
        return signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # signal only works in the main thread
        return None
