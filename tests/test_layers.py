"""The layer rule of docs/design.md §1: no import runs from a lower floor to a higher one, between the
package's layers and between the packages of experiments/; no two modules import each other, directly or
through others; and the old import paths users may hold."""

import ast
import graphlib
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "mudpit"
#: The package's layers, lowest first (tables and options are data every layer may read).
LAYERS = {"tables": 0, "options": 0, "text": 0, "terrain": 1, "vehicle": 2, "env": 3, "agents": 4}
LAYERS |= {"experiments": 5, "cli": 6, "__main__": 7}
#: The floors inside experiments/ (its __init__ docstring): a package reads its own and those below.
FLOORS = {"store": 1, "evaluation": 2, "training": 3, "calibration": 3, "checks": 3, "viewer": 3}
FLOORS |= {
    "report": 4,
    "tuning": 4,
    "reproduce": 5,
    "rollout": 5,
}  # rollout: the old path, an alias of evaluation's


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mudpit."):
            yield from (f"{node.module}.{a.name}".split(".")[1:] for a in node.names)
        elif isinstance(node, ast.Import):
            yield from (a.name.split(".")[1:] for a in node.names if a.name.startswith("mudpit."))


def test_no_module_imports_a_higher_floor():
    upward = []
    for path in SRC.rglob("*.py"):
        here = path.relative_to(SRC).with_suffix("").parts
        if here[0] == "__init__":  # the package's front door registers the Gymnasium environments
            continue
        for there in _imports(path):
            if LAYERS.get(there[0], 0) > LAYERS[here[0]]:
                upward.append(f"{'/'.join(here)} -> {'.'.join(there)}")
            inside = here[0] == there[0] == "experiments" and len(here) > 1 and len(there) > 1
            if inside and there[1] in FLOORS and here[1] in FLOORS and here[1] != there[1]:
                if FLOORS[there[1]] >= FLOORS[here[1]]:
                    upward.append(f"{'/'.join(here)} -> {'.'.join(there)}")
    assert not upward


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph() -> dict[str, set[str]]:
    """Each module of the package and the modules it imports: every import statement counts, those under
    ``TYPE_CHECKING`` and inside functions too; ``from a.b import c`` names the module ``a.b.c`` where it
    is one, else ``a.b``."""
    paths = {_module_name(p): p for p in SRC.rglob("*.py")}

    def module_of(name: str) -> str:
        while name not in paths:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for name, path in paths.items():
        graph[name] = {module_of(".".join(["mudpit", *there])) for there in _imports(path)} - {name}
    return graph


def test_no_two_modules_import_each_other():
    try:
        graphlib.TopologicalSorter(_import_graph()).prepare()
    except graphlib.CycleError as err:
        raise AssertionError(f"an import cycle: {' -> '.join(err.args[1])}") from None


def test_the_paths_the_readme_and_the_manual_show_still_import():
    from mudpit.agents import RandomPolicy, RecoveryHeuristic  # noqa: F401
    from mudpit.env import MudPitEnv  # noqa: F401
    from mudpit.experiments.evaluation import rollout
    from mudpit.experiments.report import write_report  # noqa: F401
    from mudpit.experiments.reproduce import full_plan  # noqa: F401
    from mudpit.experiments.rollout import record_trajectories

    assert record_trajectories is rollout.record_trajectories
