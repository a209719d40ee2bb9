"""The README's main job runs on the core install: nothing an optional extra brings may be imported.

The suite itself runs with every extra installed (the ``test`` extra pulls them in), so a command of
the core install that reaches for an extra would pass here and fail for a new user. This test runs the
main job's code path in a fresh interpreter in which every module that only the extras provide cannot
be imported, as on a machine with ``pip install -e .`` alone. The extra-only modules are derived from
``pyproject.toml`` and the installed distributions' metadata, so a new extra is covered unchanged."""

import importlib.metadata as md
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def _closure(requirements: list[str], project: dict) -> set[str]:
    """The distributions ``requirements`` install, transitively (``mudpit[x]`` expands to extra x)."""
    seen, todo = set(), [Requirement(r) for r in requirements]
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        if name == "mudpit":
            todo += [Requirement(r) for x in req.extras for r in project["optional-dependencies"][x]]
            continue
        if name in seen or not _installed(name):  # not here: nothing of it can be imported anyway
            continue
        seen.add(name)
        for text in md.distribution(name).requires or []:
            dep = Requirement(text)
            if dep.marker is None or dep.marker.evaluate({"extra": ""}):
                todo.append(dep)
    return seen


def extra_only_modules() -> list[str]:
    """Top-level modules every provider of which only an optional extra installs."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = _closure(project["dependencies"], project)
    extras = _closure([r for reqs in project["optional-dependencies"].values() for r in reqs], project)
    only = extras - core
    return sorted(
        module
        for module, dists in md.packages_distributions().items()
        if dists and all(canonicalize_name(d) in only for d in dists)
    )


def _installed(name: str) -> bool:
    try:
        md.distribution(name)
    except md.PackageNotFoundError:
        return False
    return True


BLOCKER = """
import sys
BLOCKED = set({blocked!r})
class ExtraOnly:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}} (an optional extra)", name=name)
        return None
already = set(sys.modules)  # the interpreter's start-up (site's .pth hooks) is not the command's doing
sys.meta_path.insert(0, ExtraOnly())
from mudpit.cli import main
code = main({argv!r})
leaked = sorted(BLOCKED & {{m.partition(".")[0] for m in set(sys.modules) - already}})
print("LEAKED", leaked)
sys.exit(code)
"""


def test_the_extras_are_what_the_blocker_hides():
    """The derivation sees the extras: the packages of the video, test and sb3 extras are hidden, and
    nothing that the core needs is."""
    blocked = extra_only_modules()
    assert {"selenium", "imageio", "rliable", "pytest"} <= set(blocked)
    assert not {"jax", "numpy", "flax", "matplotlib", "rich", "gymnasium", "scipy"} & set(blocked)


def test_the_main_job_runs_without_any_extra(tmp_path):
    """``mudpit run`` on two pits per test set and the three typical pits, extras hidden: exit 0, no
    extra-only module imported, and what the README says it prints and writes."""
    from mudpit.experiments.report import EVAL_SETS, evaluation_path
    from mudpit.terrain.scenarios import TYPICAL_SCENARIOS

    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    argv = ["run", "--out", str(tmp_path), "--scenario-limit", "2"]
    code = BLOCKER.format(blocked=extra_only_modules(), argv=argv)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    out = done.stdout
    assert "LEAKED []" in out
    assert "mudpit train --algo tampo" in out and "70.83" in out and "60.00" in out  # Table 6's TAMPO S.R.
    report = tmp_path / "report"
    for set_name in EVAL_SETS:
        for name in ("tampo", "heuristic"):
            res = json.loads(evaluation_path(report, name, set_name).read_text())
            assert res["set"] == set_name and len(res["episodes"]) == 2
            # the interval estimates (they needed the rliable extra once); one seed has no bounds
            assert res["intervals"]["success"]["mean"][1] is not None
        assert not evaluation_path(report, "ceiling", set_name).exists()  # left out without --ceiling
    markdown = (report / "report.md").read_text()
    assert (
        "The ceiling and the open-loop references are LEFT OUT" in markdown
        and "| TAMPO | tampo | 1 |" in markdown
    )
    assert f"report: {report / 'report.md'}" in out and (report / "report.html").is_file()
    for sid in TYPICAL_SCENARIOS.values():
        assert (tmp_path / sid / "pit.png").exists() and sid in out
