"""The repository's docs, README and sources name no folder of the machine they were made on: a reader
reruns a command as printed, from a checkout anywhere (results use ``runs/NAME`` and ``report/``)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Folders that only exist on some machine: a user's home, a scratch or temporary area, a mount.
MACHINE_PATH = re.compile(r"(?<![\w.~/-])/(?:work|root|home|Users|tmp|mnt|scratch|data)/[\w.+-][^\s`'\")]*")
SHIPPED = {
    "README.md": ["README.md"],
    "docs": ["**/*.md", "**/*.json", "**/*.html", "**/*.csv"],
    "src": ["**/*.py", "**/*.json"],
    "benchmarks": ["**/*.py"],
}


def _shipped_files():
    for top, patterns in SHIPPED.items():
        base = ROOT / top
        if base.is_file():
            yield base
            continue
        for pattern in patterns:
            yield from sorted(base.glob(pattern))


def test_no_machine_paths_in_docs_readme_or_sources():
    found = []
    for path in _shipped_files():
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            found += [f"{path.relative_to(ROOT)}:{number}: {m.group(0)}" for m in MACHINE_PATH.finditer(line)]
    assert not found, "absolute paths of a machine:\n" + "\n".join(found[:20])


def test_the_pattern_finds_a_machine_path_and_spares_a_tool():
    assert MACHINE_PATH.search("--out /work/repro/full/runs/tampo")
    assert MACHINE_PATH.search("(`/tmp/partial/eval`)")
    assert not MACHINE_PATH.search("`/usr/bin/time mudpit run` and runs/tampo, report/eval")
