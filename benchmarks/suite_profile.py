"""Where the test suite's time goes: each test's wall time and the XLA compiles inside it.

    python -m pytest -p benchmarks.suite_profile          # writes .suite_profile/<pid>.tsv per worker
    python benchmarks/suite_profile.py [.suite_profile]   # prints the tests and programs that cost most

As a pytest plugin (``-p``, from the repository root) it turns on ``jax_log_compiles`` and files every
"Finished XLA compilation" and "jaxpr to MLIR" record of a worker under the test that was running, with
the test's own wall time. A disk-cache hit is logged too, at the seconds it took to read. Compiles in
the processes a test starts (a ``mudpit`` command, a study's worker) are not seen: their time is in the
test's wall time only. Start from an empty compilation cache (``MUDPIT_JAX_CACHE`` or ``.jax_cache``)
to see what CI pays. Run as a script it sums the files: tests by wall time with their compile seconds
and largest programs, and compiled programs by name.
"""

from __future__ import annotations

import argparse
import collections
import logging
import os
import re
import sys
import time
from pathlib import Path

OUT = Path(os.environ.get("MUDPIT_SUITE_PROFILE", ".suite_profile"))
RECORD = re.compile(
    r"Finished (XLA compilation of|jaxpr to MLIR module conversion) (?:jit\()?([^\s)]+)\)? in ([0-9.e-]+) sec"
)


class _CompileLog(logging.Handler):
    """Files JAX's compile records under the running test."""

    def __init__(self, out):
        super().__init__(logging.DEBUG)
        self.out, self.test, self.start = out, "<collection>", time.monotonic()

    def emit(self, record):
        found = RECORD.search(record.getMessage())
        if found:
            kind = "xla" if found.group(1).startswith("XLA") else "mlir"
            self.out.write(f"{self.test}\t{kind}\t{found.group(2)}\t{found.group(3)}\n")


_HANDLER: _CompileLog | None = None


def pytest_configure(config):
    global _HANDLER
    import jax

    OUT.mkdir(exist_ok=True)
    jax.config.update("jax_log_compiles", True)
    _HANDLER = _CompileLog(open(OUT / f"{os.getpid()}.tsv", "a", buffering=1))
    logger = logging.getLogger("jax")
    logger.addHandler(_HANDLER)
    logger.setLevel(logging.DEBUG)


def pytest_runtest_setup(item):
    _HANDLER.test, _HANDLER.start = item.nodeid, time.monotonic()


def pytest_runtest_teardown(item, nextitem):
    _HANDLER.out.write(f"{item.nodeid}\twall\t-\t{time.monotonic() - _HANDLER.start}\n")


def summarise(folder: Path, top: int = 40) -> str:
    wall, seconds, by_program, count = {}, collections.Counter(), collections.Counter(), collections.Counter()
    largest = collections.defaultdict(list)
    for path in sorted(folder.glob("*.tsv")):
        for line in path.read_text().splitlines():
            test, kind, name, value = line.split("\t")
            if kind == "wall":
                wall[test] = float(value)
                continue
            seconds[test, kind] += float(value)
            if kind == "xla":
                by_program[name] += float(value)
                count[name] += 1
                largest[test].append((float(value), name))
    lines = [
        f"{len(wall)} tests, {sum(wall.values()):.0f} s of wall time in the workers, of which "
        f"{sum(v for (_, k), v in seconds.items() if k == 'xla'):.0f} s XLA compiles and "
        f"{sum(v for (_, k), v in seconds.items() if k == 'mlir'):.0f} s lowering to MLIR",
        "",
        "  wall s   xla s  mlir s  test (its largest compiles, s)",
    ]
    for test, s in sorted(wall.items(), key=lambda kv: -kv[1])[:top]:
        big = ", ".join(f"{name} {v:.1f}" for v, name in sorted(largest[test], reverse=True)[:3])
        lines.append(f"{s:8.1f} {seconds[test, 'xla']:7.1f} {seconds[test, 'mlir']:7.1f}  {test}  ({big})")
    lines += ["", "   xla s  compiles  program"]
    lines += [f"{s:8.1f} {count[name]:9d}  {name}" for name, s in by_program.most_common(top)]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, default=OUT)
    parser.add_argument("--top", type=int, default=40)
    args = parser.parse_args()
    if not list(args.folder.glob("*.tsv")):
        sys.exit(f"suite_profile: no profile in {args.folder} (python -m pytest -p benchmarks.suite_profile)")
    print(summarise(args.folder, args.top))


if __name__ == "__main__":
    main()
