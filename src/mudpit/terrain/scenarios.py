"""The paper's scenario sets (Sections 2.2.2 and 4.1; docs/design.md §2) and the scenario bank.

* Omega = S_mu x S_bm x S_d (8 x 9 x 12 = 864); train = the 768 with b_m != 3 m, interpolation test =
  the 96 with b_m = 3 m;
* extrapolation test = {0.37, 0.52, 0.68} x {1.8, 3.3, 4.8} m x {0.10, ..., 1.00} m (90), reseeded.

Every scenario carries a stable id, a_m (Eq. 4), its Perlin seed, the Eq. (44) difficulty and tier, and
the no-interference flag (Eq. 5). A :class:`ScenarioBank` stacks a set into arrays for the simulator, so
that resetting an environment is an index.
"""

from __future__ import annotations

import csv
import functools
import io
import json
from dataclasses import asdict, dataclass, fields
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.options import SET_NAMES, TABLE_FORMATS
from mudpit.tables import DRUM
from mudpit.terrain.adhesion import (
    AdhesionConfig,
    AdhesionField,
    GridSpec,
    centred_sat,
    check_mu_base,
    rasterise_perturbation,
)
from mudpit.terrain.interference import geometric_d_max, printed_formula_d_max
from mudpit.terrain.pit import DEFAULT_RIM_FILLET, PitShape, check_pit_parameters, long_semi_axis

# Section 2.2.2 grid; decimal steps written out so that ids never depend on float rounding.
S_MU = (0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70)
S_BM = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)
S_D = (0.08, 0.16, 0.24, 0.32, 0.40, 0.48, 0.56, 0.64, 0.72, 0.80, 0.88, 0.96)
INTERP_BM = 3.0
# Section 4.1 extrapolation grid.
S_MU_EXTRAP = (0.37, 0.52, 0.68)
S_BM_EXTRAP = (1.8, 3.3, 4.8)
S_D_EXTRAP = (0.10, 0.20, 0.30, 0.42, 0.50, 0.60, 0.70, 0.82, 0.90, 1.00)

#: The three typical pits of Section 4.5.1 (extrapolation set, b_m = 3.3 m), by the paper's names.
TYPICAL_SCENARIOS = {
    "easy": "extrap-mu0.68-b3.3-d0.50",
    "medium": "extrap-mu0.52-b3.3-d0.60",
    "hard": "extrap-mu0.37-b3.3-d0.70",
}
#: Training/interpolation noise seeds are the scenario's index in Omega (0..863); extrapolation seeds
#: start here, so the two ranges are disjoint by construction ("reseeding the Perlin noise", Sec. 4.1).
EXTRAP_SEED_OFFSET = 100_000

# Eq. (44) weights (w_mu, w_d, w_bm) and normalisation. The paper takes mu, d, b_m "in S^extrap", so the
# extrema are those of the extrapolation grid; the same constants score every set, so training scenarios
# may fall slightly outside [0, 1].
DIFFICULTY_WEIGHTS = (0.3, 0.5, 0.2)
DIFFICULTY_MU_RANGE = (min(S_MU_EXTRAP), max(S_MU_EXTRAP))
DIFFICULTY_BM_RANGE = (min(S_BM_EXTRAP), max(S_BM_EXTRAP))
TIERS = ("easy", "medium", "hard")


def scene_difficulty(mu_base, depth_m, b_m):
    """Eq. (44): D = 0.3 (mu_max - mu)/(mu_max - mu_min) + 0.5 d/D_drum + 0.2 (b_max - b)/(b_max - b_min)."""
    w_mu, w_d, w_b = DIFFICULTY_WEIGHTS
    mu_lo, mu_hi = DIFFICULTY_MU_RANGE
    b_lo, b_hi = DIFFICULTY_BM_RANGE
    return (
        w_mu * (mu_hi - np.asarray(mu_base)) / (mu_hi - mu_lo)
        + w_d * np.asarray(depth_m) / DRUM.diameter_m
        + w_b * (b_hi - np.asarray(b_m)) / (b_hi - b_lo)
    )


@dataclass(frozen=True)
class Scenario:
    """One mud pit of a set (lengths in m)."""

    id: str
    set: str
    mu_base: float
    b_m: float
    a_m: float
    depth: float
    noise_seed: int
    difficulty: float
    tier: str
    interference: bool  # breaks the geometric no-interference boundary (computed from the machine)
    interference_printed: bool  # breaks the printed reading of Eq. (5)
    traction_feasible: bool  # Eq. (4): h_max(+-pi/2) >= d

    @property
    def pit(self) -> PitShape:
        return PitShape(depth_m=self.depth, a_m=self.a_m, b_m=self.b_m, rim_fillet=DEFAULT_RIM_FILLET)


def scenario_id(set_name: str, mu_base: float, b_m: float, depth_m: float) -> str:
    return f"{set_name}-mu{mu_base:.2f}-b{b_m:.1f}-d{depth_m:.2f}"


def make_scenario(
    set_name: str,
    mu_base: float,
    b_m: float,
    depth_m: float,
    noise_seed: int,
    tier: str,
    kappa_a: float = 1.0,
    interference: bool | None = None,
) -> Scenario:
    """Validate one parameter triple and derive everything a scenario carries. ``interference``, when
    given, is the flag the caller computed for many pits at once (:func:`interferes`); else it is
    ``depth > geometric_d_max(b_m)``, cached per b_m (the paper's grids have a few b_m each)."""
    check_pit_parameters(depth_m, b_m)
    check_mu_base(mu_base)
    a_m = float(long_semi_axis(depth_m, mu_base, b_m, kappa_a))
    h_max_long = mu_base**2 * a_m**2 / (4.0 * depth_m)  # Eq. (4)
    return Scenario(
        id=scenario_id(set_name, mu_base, b_m, depth_m),
        set=set_name,
        mu_base=mu_base,
        b_m=b_m,
        a_m=a_m,
        depth=depth_m,
        noise_seed=int(noise_seed),
        difficulty=round(float(scene_difficulty(mu_base, depth_m, b_m)), 6),
        tier=tier,
        interference=bool(depth_m > geometric_d_max(b_m)) if interference is None else bool(interference),
        interference_printed=bool(depth_m > float(printed_formula_d_max(b_m))),
        traction_feasible=bool(h_max_long >= depth_m * (1.0 - 1e-9)),
    )


def _extrap_ranking() -> list[tuple[float, str]]:
    """(difficulty, id) of the 90 extrapolation scenarios, easiest first; ties broken by id.

    Difficulties are rounded to 1e-9 first so that float noise never decides a rank (two pairs of
    scenarios tie exactly, one of them across the Medium/Hard boundary).
    """
    return sorted(
        (round(float(scene_difficulty(m, d, b)), 9), scenario_id("extrap", m, b, d))
        for m in S_MU_EXTRAP
        for b in S_BM_EXTRAP
        for d in S_D_EXTRAP
    )


@cache
def tier_thresholds() -> tuple[float, float]:
    """Easy/Medium and Medium/Hard boundaries of D from the terciles of the extrapolation set.

    The extrapolation set is split by rank (30 per tier); each boundary is the midpoint between the
    difficulties either side of the cut. Other sets are classified by these thresholds.
    """
    d = [r[0] for r in _extrap_ranking()]
    n = len(d) // 3
    return 0.5 * (d[n - 1] + d[n]), 0.5 * (d[2 * n - 1] + d[2 * n])


def tier_of(difficulty: float) -> str:
    lo, hi = tier_thresholds()
    return TIERS[0] if difficulty < lo else TIERS[1] if difficulty < hi else TIERS[2]


@cache
def _build_set(set_name: str, kappa_a: float) -> tuple[Scenario, ...]:
    out = []
    if set_name in ("train", "interp"):
        index = 0
        for mu in S_MU:
            for b in S_BM:
                for d in S_D:
                    if (b == INTERP_BM) == (set_name == "interp"):
                        diff = float(scene_difficulty(mu, d, b))
                        out.append(make_scenario(set_name, mu, b, d, index, tier_of(diff), kappa_a))
                    index += 1
    else:
        ranking = _extrap_ranking()
        tier_by_id = {sid: TIERS[3 * rank // len(ranking)] for rank, (_, sid) in enumerate(ranking)}
        index = 0
        for mu in S_MU_EXTRAP:
            for b in S_BM_EXTRAP:
                for d in S_D_EXTRAP:
                    tier = tier_by_id[scenario_id(set_name, mu, b, d)]
                    out.append(make_scenario(set_name, mu, b, d, EXTRAP_SEED_OFFSET + index, tier, kappa_a))
                    index += 1
    return tuple(out)


def scenario_set(set_name: str, kappa_a: float = 1.0) -> tuple[Scenario, ...]:
    """All scenarios of ``train``, ``interp`` or ``extrap``, in a fixed order."""
    if set_name not in SET_NAMES:
        raise ValueError(f"unknown scenario set {set_name!r}; valid sets: {', '.join(SET_NAMES)}")
    return _build_set(set_name, float(kappa_a))


def get_scenario(scenario_id_: str, kappa_a: float = 1.0) -> Scenario:
    """Look a scenario up by id, e.g. ``extrap-mu0.37-b3.3-d0.70``."""
    set_name = scenario_id_.split("-", 1)[0]
    if set_name in SET_NAMES:
        for s in scenario_set(set_name, kappa_a):
            if s.id == scenario_id_:
                return s
    raise ValueError(
        f"unknown scenario id {scenario_id_!r}; ids look like 'train-mu0.35-b1.0-d0.08' "
        "(list them with `mudpit scenarios list --set train`)"
    )


def custom_scenario(
    mu_base: float,
    b_m: float,
    depth_m: float,
    noise_seed: int = 0,
    kappa_a: float = 1.0,
    interference: bool | None = None,
):
    """A scenario off the paper's grids (validated like the others), set name ``custom``;
    ``interference`` as :func:`make_scenario` takes it."""
    diff = float(scene_difficulty(mu_base, depth_m, b_m)) if depth_m > 0 and b_m > 0 else 0.0
    return make_scenario("custom", mu_base, b_m, depth_m, noise_seed, tier_of(diff), kappa_a, interference)


TABLE_COLUMNS = [f.name for f in fields(Scenario)]


def format_table(scenarios, fmt: str = "csv") -> str:
    """One row per scenario, every column of :class:`Scenario`."""
    rows = [asdict(s) for s in scenarios]
    if fmt == "json":
        return json.dumps(rows, indent=1)
    if fmt not in TABLE_FORMATS:
        raise ValueError(f"unknown format {fmt!r}; valid formats: {', '.join(TABLE_FORMATS)}")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


#: The array shape (ny + 1, nx + 1) of every bank's summed-area tables: the raster of the largest pits of
#: the paper's three sets (train's a_m 5.49 m and b_m 5.0 m plus the 4.5-m margin, at 0.1 m). A bank's
#: own, smaller raster is padded to it, so that every bank of n scenarios lowers to the same XLA programs
#: and the persistent compilation cache serves a new set of pits without compiling; a bank of larger pits
#: keeps its own shape. The padding is never read (see :class:`AdhesionField`).
BANK_TABLE_SHAPE = (191, 201)


class HostRecords:
    """What a bank says about its pits to code outside a trace: the scenario records and the raster's
    grid. They sit in the bank's pytree metadata under an equality that ignores them, because jit keys
    its cache on the metadata: compared, every new set of pits traced and lowered each program again
    (measured, 25-30 s of a 2-pit evaluation on this CPU with the disk cache serving the compile);
    ignored, banks of the same shapes share one compiled program. That is sound only while no traced
    code reads them, so :class:`ScenarioBank` refuses to hand them to a trace."""

    __slots__ = ("grid", "scenarios")

    def __init__(self, scenarios: tuple[Scenario, ...], grid: GridSpec):
        self.scenarios, self.grid = scenarios, grid

    def __eq__(self, other) -> bool:
        return isinstance(other, HostRecords)

    def __hash__(self) -> int:
        return hash(HostRecords)


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["mu_base", "mu_offset", "depth", "a_m", "b_m", "sat", "origin_xy", "cell_m", "table_shape"],
    meta_fields=["records", "rim_fillet"],
)
@dataclass(frozen=True)
class ScenarioBank:
    """A whole set as arrays (float32): pit parameters and the adhesion rasters.

    A pytree (arrays are leaves), so a bank can be a jit argument and is shared under ``vmap``; every
    bank of n scenarios with tables of one shape is the same program to jit (:class:`HostRecords`).
    ``field(i)`` gives scenario ``i``'s :class:`AdhesionField` and ``pit(i)`` its :class:`PitShape`, both
    by indexing, so they trace with ``i`` a traced integer. ``scenarios`` and ``grid`` are for code
    outside a trace (a trace that asks for them is refused); the traced lookups read the grid from the
    data leaves ``origin_xy``, ``cell_m`` and ``table_shape``.
    """

    records: HostRecords
    mu_base: jnp.ndarray  # (n,)
    mu_offset: jnp.ndarray  # (n,) mu_base + raster mean of Delta mu (see AdhesionField)
    depth: jnp.ndarray  # (n,)
    a_m: jnp.ndarray  # (n,)
    b_m: jnp.ndarray  # (n,)
    rim_fillet: float
    sat: jnp.ndarray  # (n, >= ny + 1, >= nx + 1) summed-area tables of Delta mu, padded (BANK_TABLE_SHAPE)
    origin_xy: jnp.ndarray  # (2,) grid.origin_xy
    cell_m: jnp.ndarray  # () grid.cell_m
    table_shape: jnp.ndarray  # (2,) int32 (ny + 1, nx + 1): the tables' extent inside ``sat``

    def _host(self) -> HostRecords:
        if isinstance(self.depth, jax.core.Tracer):
            raise RuntimeError(
                "a scenario bank's records (scenarios, grid) are host data and cannot be read inside "
                "jit, vmap or grad: a compiled program is shared by every bank of the same shapes, so "
                "it must read the pits from the bank's arrays"
            )
        return self.records

    @property
    def scenarios(self) -> tuple[Scenario, ...]:
        return self._host().scenarios

    @property
    def grid(self) -> GridSpec:
        return self._host().grid

    def __len__(self) -> int:
        return self.depth.shape[0]

    def pit(self, index) -> PitShape:
        return PitShape(self.depth[index], self.a_m[index], self.b_m[index], self.rim_fillet)

    def field(self, index) -> AdhesionField:
        return AdhesionField(
            mu_offset=self.mu_offset[index],
            sat=self.sat,
            index=jnp.asarray(index, dtype=jnp.int32),
            origin_xy=self.origin_xy,
            cell_m=self.cell_m,
            table_shape=self.table_shape,
        )

    def tables(self) -> np.ndarray:
        """The summed-area tables without their padding, (n, ny + 1, nx + 1) (NumPy, for checks and plots)."""
        ny, nx = self.grid.shape
        return np.asarray(self.sat)[:, : ny + 1, : nx + 1]

    def index_of(self, scenario_id_: str) -> int:
        """Position of a scenario id in this bank; ``ValueError`` listing a few valid ids otherwise."""
        for i, s in enumerate(self.scenarios):
            if s.id == scenario_id_:
                return i
        ids = [s.id for s in self.scenarios]
        shown = ", ".join(ids[:4]) + (", ..." if len(ids) > 4 else "")
        raise ValueError(f"scenario {scenario_id_!r} is not in this bank ({len(ids)}: {shown})")


def build_bank(scenarios, config: AdhesionConfig = AdhesionConfig()) -> ScenarioBank:
    """Rasterise every scenario's adhesion once, onto one common grid, and stack the set into arrays."""
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ValueError("a scenario bank needs at least one scenario")
    grid = GridSpec.for_pits([s.a_m for s in scenarios], [s.b_m for s in scenarios], config)
    table = (grid.shape[0] + 1, grid.shape[1] + 1)
    padded = tuple(max(t, b) for t, b in zip(table, BANK_TABLE_SHAPE, strict=True))
    sat = np.zeros((len(scenarios), *padded), dtype=np.float32)
    offset = np.empty(len(scenarios))
    for k, s in enumerate(scenarios):  # once per scenario at bank build, not a simulation hot path
        c, sat[k, : table[0], : table[1]] = centred_sat(
            rasterise_perturbation(s.pit, s.noise_seed, grid, config), grid.cell_m
        )
        offset[k] = s.mu_base + c
    as32 = lambda name: jnp.asarray([getattr(s, name) for s in scenarios], dtype=jnp.float32)  # noqa: E731
    return ScenarioBank(
        records=HostRecords(scenarios, grid),
        mu_base=as32("mu_base"),
        mu_offset=jnp.asarray(offset, dtype=jnp.float32),
        depth=as32("depth"),
        a_m=as32("a_m"),
        b_m=as32("b_m"),
        rim_fillet=DEFAULT_RIM_FILLET,
        sat=jnp.asarray(sat),
        origin_xy=jnp.asarray(grid.origin_xy, dtype=jnp.float32),
        cell_m=jnp.float32(grid.cell_m),
        table_shape=jnp.asarray(table, dtype=jnp.int32),
    )


def constraints_report(kappa_a: float = 1.0) -> tuple[list[dict], list[dict]]:
    """d_max per b_m (geometric check beside the printed Eq. 5) and violation counts per set."""
    per_bm = [
        {
            "b_m": b,
            "d_max_geometric": round(geometric_d_max(b), 3),
            "d_max_printed_eq5": round(float(printed_formula_d_max(b)), 3),
        }
        for b in sorted(set(S_BM) | set(S_BM_EXTRAP))
    ]
    per_set = []
    for name in SET_NAMES:
        sc = scenario_set(name, kappa_a)
        per_set.append(
            {
                "set": name,
                "scenarios": len(sc),
                "traction_infeasible_eq4": sum(not s.traction_feasible for s in sc),
                "interference_geometric": sum(s.interference for s in sc),
                "interference_printed_eq5": sum(s.interference_printed for s in sc),
                "breaks_either": sum(s.interference or not s.traction_feasible for s in sc),
            }
        )
    return per_bm, per_set
