"""Users' own pits: a CSV file of them, or :class:`~mudpit.terrain.scenarios.Scenario` objects.

A CSV of pits has a header line, then one row per pit: columns ``mu_base``, ``b_m``, ``depth``
(required) and ``a_m``, ``noise_seed``, ``id`` (optional; a_m defaults to Eq. (4)'s
max(b_m, 2 d / mu_base), noise_seed to 0, id to ``custom-muMU-bBM-dDEPTH``, the values as written:
``custom-mu0.45-b2.0-d0.30`` in the paper's precision, more digits where the row has them, so distinct
pits never share an id; two rows that differ only in a_m or noise_seed get them appended too). A UTF-8
byte-order mark (as spreadsheet programs write) and spaces around the header's names are accepted.

:func:`read_scenarios_csv` reads such a file, :func:`checked_scenarios` checks Scenario objects, and
:func:`user_scenarios` takes either. Every problem of every pit is reported in one ``ValueError``, one
line each (the first :data:`SHOWN_PROBLEMS`, then their count), blamed on the column that has it: a
column's own checks come first, and the checks that combine columns (the rim slope, a_m against b_m and
Eq. (4)) run only once every column is good.

A pit must be one the terrain can build (positive depth and b_m, a_m >= b_m and at or above Eq. (4)'s
traction bound 2 d / mu_base, mu_base +- A_perlin physical) and lie inside the :class:`PitEnvelope`, the
pits the observation of Eq. (7) is normalised for (:mod:`mudpit.env.observation`: the paper's three
sets). Outside it a learned policy would see inputs it never met in training, clipped into range.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mudpit.env.config import EnvConfig
from mudpit.env.observation import scenario_observation_bounds
from mudpit.options import SET_NAMES
from mudpit.terrain.adhesion import check_mu_base
from mudpit.terrain.pit import check_pit_parameters
from mudpit.terrain.scenarios import Scenario, custom_scenario, scenario_set

CSV_REQUIRED = ("mu_base", "b_m", "depth")
CSV_OPTIONAL = ("a_m", "noise_seed", "id")
#: Relative slack of the envelope checks, so that a paper pit exactly on a bound passes after rounding.
_ENVELOPE_TOL = 1e-9
#: Perlin seeds are 32-bit signed integers in the terrain layer.
_NOISE_SEED_END = 2**31
#: How many bad values a refusal names, one line each, before it gives the count of the rest.
SHOWN_PROBLEMS = 20


@dataclass(frozen=True)
class PitEnvelope:
    """The pits the observation is normalised for (SI units).

    The observation scales mu_eff over [mu_min - A_perlin, mu_max + A_perlin], and the field under a pit
    spans mu_base +- A_perlin, so mu_base must lie in [mu_min, mu_max]; h_sink over [0, deepest pit];
    g_c over [0, steepest rim slope 2 d / b_m]; r_s over [0, r_max], r_max being the largest semi-axis
    of the paper's sets plus margins for driving on past the rim.
    """

    mu_base_lo: float
    mu_base_hi: float
    depth_max_m: float
    rim_slope_max: float
    semi_axis_max_m: float


def pit_envelope(config: EnvConfig) -> PitEnvelope:
    """The envelope of ``config``'s observation (its mu_min, mu_max, A_perlin; the paper's sets' extrema)."""
    paper = [s for name in SET_NAMES for s in scenario_set(name)]
    bounds = scenario_observation_bounds(config, paper)
    return PitEnvelope(
        mu_base_lo=bounds.mu_lo + config.a_perlin,
        mu_base_hi=bounds.mu_hi - config.a_perlin,
        depth_max_m=bounds.h_sink_max_m,
        rim_slope_max=bounds.g_c_max,
        # to the centimetre above, as the docs state it (5.49 m, not train's 5.486 m): a user's 5.49 passes,
        # well inside the observation's margin past the rim and the soil patch (vehicle.soil)
        semi_axis_max_m=math.ceil(100.0 * max(max(s.a_m, s.b_m) for s in paper) - 1e-9) / 100.0,
    )


# ---- checks on numbers (each returns why the value is bad, or None) ---------------------------------------


def _above(value: float, limit: float) -> bool:
    return value > limit * (1.0 + _ENVELOPE_TOL)


def _terrain_refusal(check) -> str | None:
    try:
        check()
    except ValueError as err:
        return str(err)
    return None


def _mu_base_problem(mu: float, envelope: PitEnvelope) -> str | None:
    lo, hi = envelope.mu_base_lo, envelope.mu_base_hi
    if mu < lo * (1.0 - _ENVELOPE_TOL) or _above(mu, hi):
        return (
            f"outside [{lo:.4g}, {hi:.4g}], the nominal adhesion the observation is normalised for "
            "(EnvConfig.mu_min to mu_max: beyond it mu_eff = mu_base +- A_perlin would be clipped)"
        )
    return _terrain_refusal(lambda: check_mu_base(mu))


def _depth_problem(depth: float, envelope: PitEnvelope) -> str | None:
    refusal = _terrain_refusal(lambda: check_pit_parameters(depth, 1.0))
    if refusal is None and _above(depth, envelope.depth_max_m):
        limit = envelope.depth_max_m
        return f"deeper than the deepest pit the observation is normalised for ({depth:.4g} > {limit:.4g} m)"
    return refusal


def _b_m_problem(b_m: float, envelope: PitEnvelope) -> str | None:
    refusal = _terrain_refusal(lambda: check_pit_parameters(1.0, b_m))
    if refusal is None and _above(b_m, envelope.semi_axis_max_m):
        limit = envelope.semi_axis_max_m
        return f"wider than the observation's radial bound ({b_m:.4g} > {limit:.4g} m)"
    return refusal


def _a_m_problem(a_m: float, envelope: PitEnvelope) -> str | None:
    if _above(a_m, envelope.semi_axis_max_m):
        return f"longer than the observation's radial bound ({a_m:.4g} > {envelope.semi_axis_max_m:.4g} m)"
    return None


def _noise_seed_problem(seed: int, envelope: PitEnvelope) -> str | None:
    return None if 0 <= seed < _NOISE_SEED_END else "must lie in [0, 2^31)"


_COLUMN_PROBLEM = {
    "mu_base": _mu_base_problem,
    "depth": _depth_problem,
    "b_m": _b_m_problem,
    "a_m": _a_m_problem,
    "noise_seed": _noise_seed_problem,
}


def _column_problems(values: dict, envelope: PitEnvelope) -> list[tuple[str, str]]:
    """(column, why) of every value that is bad on its own."""
    whys = ((col, _COLUMN_PROBLEM[col](value, envelope)) for col, value in values.items())
    return [(col, why) for col, why in whys if why is not None]


def _combined_problems(values: dict, envelope: PitEnvelope) -> list[tuple[str, str]]:
    """(column, why) of the checks across columns; every value must already be good on its own."""
    mu, b_m, depth, a_m = values["mu_base"], values["b_m"], values["depth"], values.get("a_m")
    problems = []
    slope = 2.0 * depth / b_m
    if _above(slope, envelope.rim_slope_max):
        limit = envelope.rim_slope_max
        why = f"rim slope 2 d / b_m steeper than the observation's bound ({slope:.4g} > {limit:.4g})"
        problems.append(("b_m", why))
    traction_a_m = 2.0 * depth / mu
    if a_m is None:
        if _above(traction_a_m, envelope.semi_axis_max_m):
            why = (
                f"not given, so Eq. (4) makes it 2 d / mu_base = {traction_a_m:.4g} m, longer than the "
                f"observation's radial bound {envelope.semi_axis_max_m:.4g} m (a shallower pit or a higher "
                "mu_base fits)"
            )
            problems.append(("a_m", why))
    elif a_m < b_m:
        problems.append(("a_m", f"the long semi-axis must be >= b_m = {b_m:.4g} m"))
    elif a_m < traction_a_m * (1.0 - _ENVELOPE_TOL):
        why = f"below Eq. (4)'s traction bound 2 d / mu_base = {traction_a_m:.4g} m (wall too steep to climb)"
        problems.append(("a_m", why))
    return problems


def _pit_problems(values: dict, envelope: PitEnvelope) -> list[tuple[str, str]]:
    """(column, why) of a pit's values: each column's own, else the combined checks."""
    return _column_problems(values, envelope) or _combined_problems(values, envelope)


# ---- a CSV file of pits -----------------------------------------------------------------------------------


def read_scenarios_csv(path, config: EnvConfig = EnvConfig()) -> tuple[Scenario, ...]:
    """The pits of a CSV file as scenarios (the module docstring gives the columns and the checks).

    Every bad row is reported in one ``ValueError``, one line each: ``FILE:LINE: column = value: why``
    (the first :data:`SHOWN_PROBLEMS`, then how many more). The interference flag of every pit is
    computed at once (:func:`~mudpit.terrain.interference.interferes`), with a bar on a terminal.
    """
    path = Path(path)
    header, rows = _csv_rows(path)
    _check_header(path, header)
    if not rows:
        raise ValueError(f"{path}: no pits (a header line, then one row per pit)")
    envelope = pit_envelope(config)
    errors, good = [], []
    for line, row in rows:
        problems, scenario = _scenario_of_row(row, envelope)
        errors += [f"{path}:{line}: {col} = {val!r}: {why}" for col, val, why in problems]
        if not problems:
            good.append((line, row, scenario))
    errors += _repeated_ids(path, good)
    if errors:
        raise ValueError(_problem_list(f"in {path}", errors))
    flags = _interference_flags([s for _, _, s in good])
    return tuple(
        dataclasses.replace(s, interference=bool(f)) for (_, _, s), f in zip(good, flags, strict=True)
    )


def _problem_list(where: str, errors: list[str]) -> str:
    """The refusal of many bad values: their count, the first :data:`SHOWN_PROBLEMS`, one a line, and how
    many more there are (a file of 10,000 bad rows is a few lines, not 10,001)."""
    more = len(errors) - SHOWN_PROBLEMS
    tail = [f"... and {more} more (fix these and run again to see the rest)"] if more > 0 else []
    return f"{len(errors)} bad value(s) {where}:\n" + "\n".join(errors[:SHOWN_PROBLEMS] + tail)


def _repeated_ids(path: Path, good: list) -> list[str]:
    """The refusals of rows whose id another row has. An id the user wrote must be unique; an automatic
    id (the row's values) is made longer by a_m and noise_seed where two rows share it, and two rows that
    still share it hold the same pit twice."""
    lines_of: dict[str, list[int]] = {}
    for k, (_, _, scenario) in enumerate(good):
        lines_of.setdefault(scenario.id, []).append(k)
    for sid, ks in lines_of.items():
        automatic = all(not (good[k][1].get("id") or "").strip() for k in ks)
        if automatic and len({(good[k][2].a_m, good[k][2].noise_seed) for k in ks}) > 1:
            for k in ks:
                line, row, s = good[k]
                good[k] = (line, row, dataclasses.replace(s, id=f"{sid}-a{s.a_m!r}-s{s.noise_seed}"))
    errors, line_of_id = [], {}
    for line, row, scenario in good:
        sid = scenario.id
        if sid in line_of_id:
            first = line_of_id[sid]
            why = (
                f"repeats the id of line {first}; give each pit its own id"
                if (row.get("id") or "").strip()
                else f"the same pit as line {first} (every value equal); remove one of them, or give the "
                "rows an id column to keep both"
            )
            errors.append(f"{path}:{line}: id = {sid!r}: {why}")
        else:
            line_of_id[sid] = line
    return errors


#: Pits from which :func:`_interference_flags` shows a bar (a terminal only): a few seconds of work.
_BAR_FROM_PITS = 1000


def _stderr_is_terminal() -> bool:
    import sys

    return sys.stderr.isatty()


def _interference_flags(scenarios: list[Scenario]):
    """The geometric interference flag of every pit, in vectorised blocks, with a bar on stderr while
    many are computed (:func:`~mudpit.terrain.interference.interferes`)."""
    from mudpit.terrain.interference import interferes

    depth = [s.depth for s in scenarios]
    b_m = [s.b_m for s in scenarios]
    if len(scenarios) < _BAR_FROM_PITS or not _stderr_is_terminal():
        return interferes(depth, b_m)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("checking pit geometry"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True, force_terminal=True), transient=True) as bar:
        task = bar.add_task("", total=len(scenarios))
        return interferes(depth, b_m, on_block=lambda done, _: bar.update(task, completed=done))


def _csv_rows(path: Path) -> tuple[list[str], list[tuple[int, dict]]]:
    """(header names, stripped, and (line number, row) pairs) of a CSV file; unreadable: ``ValueError``."""
    try:
        # utf-8-sig drops the byte-order mark Excel and others write, which would glue onto "mu_base"
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            header = [name.strip() for name in reader.fieldnames or []]
            reader.fieldnames = header
            rows = [(reader.line_num, row) for row in reader]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ValueError(f"{path}: cannot read it as CSV ({err})") from None
    return header, rows


def _check_header(path: Path, header: list[str]) -> None:
    missing = [c for c in CSV_REQUIRED if c not in header]
    unknown = [c for c in header if c not in CSV_REQUIRED + CSV_OPTIONAL]
    repeated = sorted({c for c in header if header.count(c) > 1})
    if missing or unknown or repeated:
        found = [f"missing {missing}"] * bool(missing) + [f"unknown {unknown}"] * bool(unknown)
        found += [f"repeated {repeated}"] * bool(repeated)
        raise ValueError(
            f"{path}: columns must be {', '.join(CSV_REQUIRED)} and optionally {', '.join(CSV_OPTIONAL)}, "
            f"each once; " + "; ".join(found)
        )


def _parsed_row(row: dict) -> tuple[list[tuple[str, str]], dict]:
    """((column, why) of the fields that are not numbers, the numbers of the others) of one CSV row."""
    problems, values = [], {}
    for col in ("mu_base", "b_m", "depth", "a_m", "noise_seed"):
        text = (row.get(col) or "").strip()
        if not text:
            if col in CSV_REQUIRED:
                problems.append((col, "missing"))
            continue
        try:
            value = int(text) if col == "noise_seed" else float(text)
        except ValueError:
            problems.append((col, "not an integer" if col == "noise_seed" else "not a number"))
            continue
        if math.isfinite(value):
            values[col] = value
        else:
            problems.append((col, "not finite"))
    return problems, values


def _scenario_of_row(row: dict, envelope: PitEnvelope) -> tuple[list, Scenario | None]:
    """(problems as (column, value, why), the scenario or None) of one CSV row."""
    if None in row:
        return [("(extra)", ",".join(row[None]), "more fields than the header has columns")], None
    problems, values = _parsed_row(row)
    problems += _column_problems(values, envelope)
    if not problems:
        problems = _combined_problems(values, envelope)
    if problems:
        return [(col, (row.get(col) or "").strip(), why) for col, why in problems], None
    mu, b_m, depth, a_m = values["mu_base"], values["b_m"], values["depth"], values.get("a_m")
    # a_m = max(b_m, kappa_a 2 d / mu_base) (Eq. 4) reproduces a given a_m with kappa_a >= 1
    kappa_a = max(1.0, a_m * mu / (2.0 * depth)) if a_m is not None else 1.0
    # the interference flag is computed for every row at once (read_scenarios_csv)
    scenario = custom_scenario(mu, b_m, depth, values.get("noise_seed", 0), kappa_a, interference=False)
    sid = (row.get("id") or "").strip() or _automatic_id(mu, b_m, depth)
    return [], dataclasses.replace(scenario, id=sid, a_m=scenario.a_m if a_m is None else a_m)


def _automatic_id(mu: float, b_m: float, depth: float) -> str:
    """``custom-muMU-bBM-dDEPTH``: the paper's precision (mu and d to 2 decimals, b_m to 1) where it
    holds the value exactly, else the value's shortest exact form, so that two distinct pits never
    share an id (0.4512 and 0.4538 both rounded to 0.45 did)."""

    def shown(value: float, decimals: int) -> str:
        short = f"{value:.{decimals}f}"
        return short if float(short) == value else repr(float(value))

    return f"custom-mu{shown(mu, 2)}-b{shown(b_m, 1)}-d{shown(depth, 2)}"


# ---- Scenario objects, and either ------------------------------------------------------------------------


def checked_scenarios(scenarios, config: EnvConfig = EnvConfig()) -> tuple[Scenario, ...]:
    """``scenarios`` (Scenario objects, or one) as a tuple, each checked against ``config``'s envelope.

    Every problem is reported in one ``ValueError``, one line each: ``scenario ID: field = value: why``;
    so is anything that is not a Scenario, and an id that repeats (resets pick pits by id).
    """
    scenarios = (scenarios,) if isinstance(scenarios, Scenario) else tuple(scenarios)
    if not scenarios:
        raise ValueError("scenarios must hold at least one pit")
    strangers = [
        f"{type(s).__name__} at [{i}]" for i, s in enumerate(scenarios) if not isinstance(s, Scenario)
    ]
    if strangers:
        raise ValueError(
            "scenarios must be mudpit.terrain.scenarios.Scenario objects (or a CSV path), got "
            + ", ".join(strangers)
        )
    envelope = pit_envelope(config)
    errors, seen = [], set()
    for s in scenarios:
        values = {"mu_base": s.mu_base, "b_m": s.b_m, "depth": s.depth, "a_m": s.a_m}
        errors += [
            f"scenario {s.id!r}: {col} = {values[col]:.4g}: {why}"
            for col, why in _pit_problems(values, envelope)
        ]
        if s.id in seen:
            errors.append(f"scenario {s.id!r}: the id repeats; give each pit its own id")
        seen.add(s.id)
    if errors:
        raise ValueError(_problem_list("in scenarios", errors))
    return scenarios


def user_scenarios(scenarios, config: EnvConfig = EnvConfig()) -> tuple[Scenario, ...]:
    """A user's pits: a CSV path (str or PathLike, :func:`read_scenarios_csv`) or Scenario objects
    (:func:`checked_scenarios`), checked against ``config``'s envelope."""
    if isinstance(scenarios, str) and scenarios in SET_NAMES:
        raise ValueError(
            f"scenarios={scenarios!r} names a scenario set; pass scenario_set={scenarios!r} "
            "(scenarios takes a CSV path or Scenario objects)"
        )
    if isinstance(scenarios, (str, os.PathLike)):
        return read_scenarios_csv(scenarios, config)
    if isinstance(scenarios, (Scenario, Sequence)):
        return checked_scenarios(scenarios, config)
    raise ValueError(
        f"scenarios must be a CSV path or a sequence of Scenario objects, got {type(scenarios).__name__}"
    )
