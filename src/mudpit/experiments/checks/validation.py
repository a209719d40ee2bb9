"""The simulator's validation checks (docs/design.md §3, checks 1-6) and the straight-climb outcome map.

The paper's measured data are not public, so each check compares the simulator with physics nobody here
wrote: a moment balance, articulated-vehicle kinematics, traction theory on an incline, rest and
robustness, and the rigid-ground pit climbs of docs/design.md §3. Each check returns
:class:`CheckResult` with the measured value, the threshold and pass/fail; ``mudpit validate`` prints
them and writes the figures.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.env.config import EnvConfig
from mudpit.env.params import drum_lead_m, start_drum_xy
from mudpit.experiments.checks.simulate import constant_commands, rollout, settled, uniform_terrain
from mudpit.tables import DRUM, FRONT_FRAME, REAR_FRAME, REAR_WHEEL, WHEELBASE_M, paper_boundaries
from mudpit.terrain.pit import max_climb_height
from mudpit.terrain.scenarios import TYPICAL_SCENARIOS, build_bank, get_scenario, scenario_set
from mudpit.vehicle.geometry import static_axle_loads
from mudpit.vehicle.model import Command, bank_terrain, init_state, step
from mudpit.vehicle.params import G, VehicleParams
from mudpit.vehicle.presets import DEFAULT_VEHICLE
from mudpit.vehicle.tuning import VehicleTuning, drive_tractive_limits, vehicle_tuning

L_F = DRUM.cg_longitudinal_m  # joint to drum centre
L_R = REAR_WHEEL.cg_longitudinal_m  # joint to rear axle


@dataclass
class CheckResult:
    name: str
    measured: float | list
    threshold: str
    passed: bool
    details: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict, repr=False)  # time series for the figures (not in JSON)

    def summary(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("series")
        return d


# ----- 1. static load split ------------------------------------------------------------------------------
def tables_moment_balance() -> tuple[float, float]:
    """Drum and rear-axle loads (N) straight from Tables 1 and 3: moments about the rear axle."""
    x_rear = -REAR_WHEEL.cg_longitudinal_m
    moment = (
        FRONT_FRAME.mass_kg * (FRONT_FRAME.cg_longitudinal_m - x_rear)
        + DRUM.mass_kg * (DRUM.cg_longitudinal_m - x_rear)
        + REAR_FRAME.mass_kg * (-REAR_FRAME.cg_longitudinal_m - x_rear)
    )
    total = FRONT_FRAME.mass_kg + DRUM.mass_kg + REAR_FRAME.mass_kg + 2 * REAR_WHEEL.mass_kg
    front = G * moment / WHEELBASE_M
    return front, G * total - front


def check_static_load_split(params: VehicleParams = DEFAULT_VEHICLE) -> CheckResult:
    terrain = uniform_terrain(0.6)
    _, sensors = rollout(settled(terrain, params, 0.0), constant_commands(20), terrain, params)
    fn = np.asarray(sensors.normal_force[-1])
    expected = tables_moment_balance()
    err = [abs(fn[0] - expected[0]) / expected[0], abs(fn[1:].sum() - expected[1]) / expected[1]]
    return CheckResult(
        "static_load_split",
        measured=[round(float(fn[0]), 1), round(float(fn[1:].sum()), 1)],
        threshold="drum and rear-axle loads within 2 % of the Table 1/3 moment balance",
        passed=max(err) <= 0.02,
        details={"expected_N": [round(e, 1) for e in expected], "relative_error": [round(e, 5) for e in err]},
    )


# ----- 2. steady turning ---------------------------------------------------------------------------------
def kinematic_radius(delta_rad):
    """Drum-centre turning radius of an articulated vehicle without slip: (L_f cos d + L_r) / sin d."""
    return (L_F * np.cos(delta_rad) + L_R) / np.sin(delta_rad)


def _circle_radius(xy: np.ndarray) -> float:
    a = np.c_[2 * xy, np.ones(len(xy))]
    c = np.linalg.lstsq(a, (xy**2).sum(1), rcond=None)[0]
    return float(np.sqrt(c[2] + c[0] ** 2 + c[1] ** 2))


def check_steady_turning(
    params: VehicleParams = DEFAULT_VEHICLE, angles_deg=(10.0, 20.0, 30.0), speed_mps: float = 1.0
) -> CheckResult:
    """Fixed articulation on flat wet clay (mu 0.5): the drum path's radius against kinematics."""
    terrain = uniform_terrain(0.5)
    start = settled(terrain, params, 0.0)
    sw_per_rad = params.steering.steering_wheel_max_deg / params.steering.articulation_limit_rad
    rows = []
    for deg in angles_deg:
        cmd = constant_commands(300, np.deg2rad(deg) * sw_per_rad, speed_mps)
        _, s = rollout(start, cmd, terrain, params)
        xy = np.asarray(s.drum_pos[150:, :2])
        delta = float(np.mean(np.asarray(s.articulation[150:])))
        r_sim, r_kin = _circle_radius(xy), float(kinematic_radius(delta))
        slip_angles = np.degrees(np.asarray(s.wheel_slip_angle[150:]).mean(0))
        rows.append(
            {
                "articulation_deg": round(np.degrees(delta), 2),
                "radius_sim_m": round(r_sim, 3),
                "radius_kinematic_m": round(r_kin, 3),
                "deviation": round((r_sim - r_kin) / r_kin, 4),
                "slip_angle_deg_drum_left_right": [round(float(a), 2) for a in slip_angles],
            }
        )
    dev = [r["deviation"] for r in rows]
    return CheckResult(
        "steady_turning",
        measured=dev,
        threshold="0 <= (R_sim - R_kin)/R_kin <= 0.10 (understeer side, within 10 %) at 10-30 deg",
        passed=all(0.0 <= d <= 0.10 for d in dev),
        details={
            "rows": rows,
            "why": "the rear tyres run at positive slip angles and the 2.13 m rigid drum scrubs (its ends "
            "must slide laterally in a turn), so the machine turns wider than the no-slip geometry",
        },
    )


# ----- 3. S-shaped manoeuvre ----------------------------------------------------------------------------
def kinematic_yaw(time_s, delta, delta_rate, speed, yaw0):
    """Front-frame yaw of an articulated vehicle without slip, from the articulation history:
    d(yaw)/dt = (v_f sin d + L_r d') / (L_f cos d + L_r)."""
    rate = (speed * np.sin(delta) + L_R * delta_rate) / (L_F * np.cos(delta) + L_R)
    dt = np.diff(time_s, prepend=time_s[0])
    return yaw0 + np.cumsum(rate * dt)


def r_squared(y, y_hat) -> float:
    return float(1.0 - np.sum((y - y_hat) ** 2) / np.sum((y - np.mean(y)) ** 2))


def s_manoeuvre(params: VehicleParams, mu: float, seconds: float = 48.0, period_s: float = 16.0):
    """2.5 km/h with the steering wheel swept sinusoidally to +-1500 deg (Section 2.2.2, Figs. 8-11)."""
    terrain = uniform_terrain(mu)
    n = round(seconds / params.control_dt_s)
    t = (np.arange(n) + 1) * params.control_dt_s
    sw = params.steering.steering_wheel_max_deg * np.sin(2 * np.pi * t / period_s)
    cmd = Command(jnp.asarray(sw, jnp.float32), jnp.full((n,), 2.5 / 3.6, jnp.float32))
    _, s = rollout(settled(terrain, params, 0.0), cmd, terrain, params)
    yaw = np.unwrap(np.asarray(s.yaw))
    delta = np.asarray(s.articulation)
    speed = np.asarray(s.drum_velocity_body[:, 0])
    yaw_kin = kinematic_yaw(t, delta, np.gradient(delta, t), speed, yaw[0])
    v = np.asarray(s.drum_velocity_body)
    moving = np.abs(v[:, 0]) > 0.3  # side-slip is undefined while the machine is still starting off
    return {
        "time": t,
        "steering_wheel_deg": sw,
        "xy": np.asarray(s.drum_pos[:, :2]),
        "yaw": yaw,
        "yaw_kinematic": yaw_kin,
        "articulation": delta,
        "drum_sideslip": np.where(moving, np.arctan2(v[:, 1], np.abs(v[:, 0])), np.nan),
        "r2_yaw": r_squared(yaw, yaw_kin),
    }


def check_s_manoeuvre(params: VehicleParams = DEFAULT_VEHICLE) -> CheckResult:
    """Dry soil: rigid ground, mu 0.7; wet soil road after rain: the wet-clay model, mu 0.5 (at mu 0.4
    the machine digs in during the turns on our wet clay: see the outcome map)."""
    dry = s_manoeuvre(params.replace(mud=False), 0.7)
    wet = s_manoeuvre(params.replace(mud=True), 0.5)
    return CheckResult(
        "s_manoeuvre",
        measured=[round(dry["r2_yaw"], 4), round(wet["r2_yaw"], 4)],
        threshold="yaw R^2 against the kinematic articulated model >= 0.95 dry, >= 0.80 wet "
        "(the paper's simulation vs measurement: 0.984 dry, 0.839 wet)",
        passed=dry["r2_yaw"] >= 0.95 and wet["r2_yaw"] >= 0.80,
        details={
            "peak_drum_sideslip_deg_dry_wet": [
                round(float(np.degrees(np.nanmax(np.abs(x["drum_sideslip"])))), 2) for x in (dry, wet)
            ]
        },
        series={"dry": dry, "wet": wet},
    )


# ----- 4. traction-limited grade ------------------------------------------------------------------------
def traction_grade_limit_deg(params: VehicleParams, mu: float) -> float:
    """Steepest grade that traction theory allows: per axle min(mu N_i, drive limit) with static load
    transfer on the slope, against grade resistance plus rolling resistance (rigid ground)."""
    front0, rear0 = static_axle_loads(params)
    weight = front0 + rear0
    m_f, cg_f, _ = params.front_body
    m_r, cg_r, _ = params.rear_body
    h_cg = (m_f * cg_f[2] + m_r * cg_r[2]) / (m_f + m_r)
    cap_front, cap_rear = drive_tractive_limits(params)
    f = params.rigid.rolling_resistance
    theta = np.radians(np.linspace(0.0, 45.0, 45001))
    transfer = weight * np.sin(theta) * h_cg / WHEELBASE_M
    n_front = front0 * np.cos(theta) - transfer
    n_rear = rear0 * np.cos(theta) + transfer
    traction = np.minimum(mu * n_front, cap_front) + np.minimum(mu * n_rear, cap_rear)
    need = weight * (np.sin(theta) + f * np.cos(theta))
    return float(np.degrees(theta[np.argmax(traction < need)]))


@functools.partial(jax.jit, static_argnames=("params", "n"))
def _grade_sweep(params: VehicleParams, n: int, mu, grades_rad):
    def one(grade_rad):
        terrain = uniform_terrain(mu, 0.0, jnp.tan(grade_rad))
        start = init_state(terrain, params, heading_rad=np.pi / 2, settle_seconds=1.0)
        _, s = rollout(start, constant_commands(n, 0.0, 1.0), terrain, params)
        return s.drum_pos[:, 1]

    return jax.vmap(one)(grades_rad)


def simulated_grade_limit_deg(params: VehicleParams, mu: float, step_deg: float = 0.5, seconds: float = 12.0):
    """Steepest plane the machine still climbs steadily (drum rising over the last 4 s), by a vmapped
    sweep of grades, starting at rest facing uphill, full forward speed command."""
    grades = np.arange(0.0, 40.0 + 1e-9, step_deg)
    n = round(seconds / params.control_dt_s)

    y = np.asarray(_grade_sweep(params, n, jnp.float32(mu), jnp.radians(jnp.asarray(grades, jnp.float32))))
    climbing = (y[:, -1] - y[:, -41]) > 0.4  # > 0.1 m/s over the last 4 s
    limit = grades[np.argmin(climbing)] - step_deg if not climbing.all() else grades[-1]
    return float(limit)


def check_traction_grade(
    params: VehicleParams = DEFAULT_VEHICLE, mus=(0.35, 0.45, 0.55, 0.70)
) -> CheckResult:
    rigid = params.replace(mud=False)
    rows = []
    for mu in mus:
        sim, theory = simulated_grade_limit_deg(rigid, mu), traction_grade_limit_deg(rigid, mu)
        rows.append(
            {"mu": mu, "sim_deg": sim, "theory_deg": round(theory, 2), "error_deg": round(sim - theory, 2)}
        )
    worst = max(abs(r["error_deg"]) for r in rows)
    return CheckResult(
        "traction_grade",
        measured=[r["sim_deg"] for r in rows],
        threshold="steepest climbable grade within 2 deg of traction theory, mu 0.35..0.70 (rigid ground)",
        passed=worst <= 2.0,
        details={"rows": rows, "worst_error_deg": worst},
    )


# ----- 5. rest and robustness ---------------------------------------------------------------------------
def check_rest_and_robustness(params: VehicleParams = DEFAULT_VEHICLE, n_envs: int = 1024, steps: int = 100):
    """At rest it stays at rest; random commands over random training pits give no NaN/Inf; a NaN command
    is caught and flagged, and the state stays finite."""
    terrain = uniform_terrain(0.5)
    start = settled(terrain, params, 0.0)
    _, rest = rollout(start, constant_commands(100), terrain, params)
    drift = float(np.linalg.norm(np.asarray(rest.drum_pos[-1] - rest.drum_pos[0])))

    # Random training pits: only those drawn are rasterised, and the bank is an argument of the jitted
    # programs (closed over, its ~100 MB of adhesion tables would be compiled in as constants).
    train = scenario_set("train")
    key = jax.random.PRNGKey(0)
    drawn = np.asarray(jax.random.randint(key, (n_envs,), 0, len(train)))
    pits, idx = np.unique(drawn, return_inverse=True)
    bank = build_bank([train[i] for i in pits])
    final, flags = _random_command_run(bank, jnp.asarray(idx), key, params, steps)
    leaves_finite = all(
        bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(final) if x.dtype != jnp.bool_
    )
    bad, _ = step(start, Command(jnp.float32(jnp.nan), jnp.float32(1.0)), terrain, params)
    caught = bool(bad.nonfinite) and all(
        bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(bad) if x.dtype != jnp.bool_
    )
    passed = drift < 0.01 and leaves_finite and not bool(np.any(flags)) and caught
    return CheckResult(
        "rest_and_robustness",
        measured={
            "rest_drift_m": drift,
            "random_steps": n_envs * steps,
            "nonfinite_flags": int(np.sum(flags)),
            "nan_command_caught": caught,
        },
        threshold="drift < 1 cm over 10 s at rest; no NaN/Inf in >= 1e5 random steps; NaN command flagged",
        passed=passed,
    )


@functools.partial(jax.jit, static_argnames=("params", "steps"))
def _random_command_run(bank, idx, key, params: VehicleParams, steps: int):
    """``steps`` random steering and speed commands for machines settled 0.5 s in pits ``idx`` of
    ``bank``; returns the final states and the per-step non-finite flags."""
    n_envs = idx.shape[0]
    s0 = jax.vmap(lambda i: init_state(bank_terrain(bank, i), params, settle_seconds=0.5))(idx)

    def body(carry, _):
        s, k = carry
        k, k1, k2 = jax.random.split(k, 3)
        cmd = Command(
            jax.random.uniform(k1, (n_envs,), minval=-1500.0, maxval=1500.0),
            jax.random.uniform(k2, (n_envs,), minval=-1.0, maxval=1.7),
        )
        s, sen = jax.vmap(lambda s, c, i: step(s, c, bank_terrain(bank, i), params))(s, cmd, idx)
        return (s, k), sen.nonfinite

    (s, _), flags = jax.lax.scan(body, (s0, key), None, length=steps)
    return s, flags


# ----- 6. rigid-ground pit climbs and full-slip sinkage -------------------------------------------------
RIGID_ESCAPES = (TYPICAL_SCENARIOS["easy"], TYPICAL_SCENARIOS["hard"])
RIGID_FAILS = ("train-mu0.35-b1.0-d0.96",)


@functools.partial(jax.jit, static_argnames=("params", "steps"))
def _straight_climb_traces(
    bank, params: VehicleParams, tuning: VehicleTuning, heading_rad, speed_mps, lead_m, steps
):
    """Per step and scenario: drum position, depth below the rim, sinkage and slip of a straight climb
    from the drum ``lead_m`` ahead of the pit centre (limited to the pit as the environment's start).
    The bank and the knobs are arguments, so climbs that differ only in them share one program."""
    idx = jnp.arange(len(bank))

    def start(i):
        drum_xy = start_drum_xy(bank.pit(i), heading_rad, lead_m, params)
        return init_state(bank_terrain(bank, i), params, drum_xy, heading_rad=heading_rad, tuning=tuning)

    s0 = jax.vmap(start)(idx)
    cmd = Command(jnp.zeros(len(bank)), jnp.full(len(bank), speed_mps))

    def body(s, _):
        s, sen = jax.vmap(lambda s, c, i: step(s, c, bank_terrain(bank, i), params, tuning))(s, cmd, idx)
        return s, (sen.drum_pos, sen.drum_depth_below_rim, sen.drum_sinkage, sen.wheel_slip[:, 0])

    return jax.lax.scan(body, s0, None, length=steps)[1]


def straight_climbs(
    params: VehicleParams,
    scenarios,
    heading_rad=np.pi / 2,
    speed_mps=1.667,
    steps=256,
    tuning=None,
    start_pose: str = "drum-over-centre",
):
    """Full-speed straight climbs from ``start_pose`` (an ``EnvConfig.start_pose``; by default the drum
    over the pit-bottom centre); returns per scenario the escape time (s or None), the highest climb (m)
    and the drum's sinkage and slip histories. ``tuning`` overrides the knobs of ``params``."""
    bank = build_bank(scenarios)
    tuning = vehicle_tuning(params) if tuning is None else tuning
    lead_m = drum_lead_m(EnvConfig(start_pose=start_pose), params)
    traces = _straight_climb_traces(
        bank, params, tuning, jnp.float32(heading_rad), jnp.float32(speed_mps), jnp.float32(lead_m), steps
    )
    pos, depth, sink, slip = (np.asarray(x) for x in traces)
    out = []
    for k, sc in enumerate(bank.scenarios):
        outside = pos[:, k, 0] ** 2 / sc.a_m**2 + pos[:, k, 1] ** 2 / sc.b_m**2 > 1.0
        first = int(np.argmax(outside)) if outside.any() else None
        upto = first + 1 if first is not None else steps
        out.append(
            {
                "id": sc.id,
                "escaped": first is not None,
                "escape_time_s": None if first is None else round((first + 1) * params.control_dt_s, 1),
                "max_climb_m": round(float(sc.depth - depth[:upto, k].min()), 3),
                "sinkage_m": sink[:, k],
                "drum_slip": slip[:, k],
            }
        )
    return out


#: Slip the drum must hold, on average over the second half of the mud climb, to count as spinning.
FULL_SLIP = 0.9


def full_slip_sinkage(params: VehicleParams, tuning: VehicleTuning | None = None) -> dict:
    """Mud on, straight full-speed climb of the hardest pit (knobs ``tuning``, default those of
    ``params``): the drum's mean slip over the second half of the run and how much deeper it has sunk
    by the end than at the start (m)."""
    (mud,) = straight_climbs(params.replace(mud=True), [get_scenario(RIGID_FAILS[0])], tuning=tuning)
    slip = mud["drum_slip"]
    return {
        "drum_slip_second_half": round(float(np.mean(slip[len(slip) // 2 :])), 3),
        "extra_sinkage_m": round(float(mud["sinkage_m"][-1] - mud["sinkage_m"][0]), 3),
    }


def check_rigid_climbs_and_sinkage(params: VehicleParams = DEFAULT_VEHICLE) -> CheckResult:
    """Mud off, the drive escapes the two easier typical pits and fails the hardest training pit. Mud on,
    a drum spinning at full slip digs in (slip sinkage). The check is about the soil, so it spins the
    drum with the drive at the top of its documented range (60 % of the weight), and reports the fitted
    world's own, torque-limited drive beside it (31.6 %: on this pit's wet bottom about the adhesion
    limit of the sunk drum, so it spins and digs too)."""
    rigid = straight_climbs(params.replace(mud=False), [get_scenario(i) for i in RIGID_ESCAPES + RIGID_FAILS])
    expect = [True] * len(RIGID_ESCAPES) + [False] * len(RIGID_FAILS)
    rigid_ok = all(r["escaped"] == e for r, e in zip(rigid, expect, strict=True))
    strongest = params.replace(drive=dataclasses.replace(params.drive, tractive_fraction=0.60))
    spinning = full_slip_sinkage(params, vehicle_tuning(strongest))  # the same program, other knobs
    own_drive = full_slip_sinkage(params)
    return CheckResult(
        "rigid_climbs_and_full_slip_sinkage",
        measured={
            "rigid": [{k: r[k] for k in ("id", "escaped", "escape_time_s", "max_climb_m")} for r in rigid],
            "drive_at_range_top": spinning,
            "own_drive": own_drive,
        },
        threshold="mud off: escapes " + ", ".join(RIGID_ESCAPES) + f" and fails {RIGID_FAILS[0]}; mud on, "
        f"drive at 60 % of the weight: the drum spins (slip >= {FULL_SLIP}) and sinks > 5 cm deeper",
        passed=rigid_ok
        and spinning["drum_slip_second_half"] >= FULL_SLIP
        and spinning["extra_sinkage_m"] > 0.05,
    )


# ----- outcome map ----------------------------------------------------------------------------------
#: The paper's capability boundaries of its best policy (Section 4.5.2): deepest escaped pit per
#: (b_m, mu_base), m, from Tables 7-8 and, for b_m 4.8 m, the text (which gives no mu 0.52 value).
PAPER_BOUNDARIES = paper_boundaries()


def compare_with_paper_boundaries(rows) -> list[dict]:
    """Deepest pit the straight climb escapes per (b_m, mu_base) of :data:`PAPER_BOUNDARIES`, by the short
    axis, the long axis and either (the paper's policy was free to leave by either), beside the paper's.

    rows: outcome-map rows with ``b_m``, ``mu_base``, ``depth``, ``short_escaped``, ``long_escaped``."""
    boundary = []
    for (b, mu), d_paper in PAPER_BOUNDARIES.items():
        cell = [r for r in rows if r["b_m"] == b and r["mu_base"] == mu]
        deepest = {
            axis: max([r["depth"] for r in cell if r[f"{axis}_escaped"]], default=0.0)
            for axis in ("short", "long")
        }
        deepest["either"] = max(deepest.values())
        boundary.append(
            {
                "b_m": b,
                "mu_base": mu,
                "paper_deepest_escape_m": d_paper,
                "straight_short_axis_deepest_escape_m": deepest["short"],
                "straight_long_axis_deepest_escape_m": deepest["long"],
                "straight_deepest_escape_m": deepest["either"],
                "beats_paper": deepest["either"] > d_paper,
            }
        )
    return boundary


def outcome_map(
    params: VehicleParams = DEFAULT_VEHICLE,
    sets=("train", "interp", "extrap"),
    start_pose: str = EnvConfig().start_pose,
) -> dict:
    """Straight full-speed climbs over whole sets, short axis (heading +y) and long axis (heading +x),
    from the environment's start pose (default: its default), beside the Eq. (3) point-contact
    prediction (escape iff h_max(phi) >= d with mu_base).

    The paper's policy could leave a pit by either axis, so the comparison with its boundaries counts a
    pit as escaped by the straight climb if either axis escapes it."""
    scenarios = [s for name in sets for s in scenario_set(name)]
    rows = {
        s.id: {"id": s.id, "set": s.set, "mu_base": s.mu_base, "b_m": s.b_m, "a_m": s.a_m, "depth": s.depth}
        for s in scenarios
    }
    for axis, heading in (("short", np.pi / 2), ("long", 0.0)):
        for r in straight_climbs(params, scenarios, heading_rad=heading, start_pose=start_pose):
            row = rows[r["id"]]
            row[f"{axis}_escaped"] = r["escaped"]
            row[f"{axis}_max_climb_m"] = r["max_climb_m"]
            row[f"{axis}_escape_time_s"] = r["escape_time_s"]
    for s in scenarios:
        row = rows[s.id]
        row["either_escaped"] = row["short_escaped"] or row["long_escaped"]
        for axis, phi in (("short", 0.0), ("long", np.pi / 2)):
            row[f"{axis}_eq3_escapes"] = bool(float(max_climb_height(s.pit, s.mu_base, phi)) >= s.depth)
    boundary = compare_with_paper_boundaries(list(rows.values()))
    success_rate = [
        {
            "set": name,
            "scenarios": len(members),
            **{
                f"{axis}_axis_sr_pct": round(100.0 * np.mean([r[f"{axis}_escaped"] for r in members]), 2)
                for axis in ("short", "long", "either")
            },
        }
        for name in sets
        for members in [[r for r in rows.values() if r["set"] == name]]
    ]
    return {"rows": list(rows.values()), "paper_boundary_comparison": boundary, "success_rate": success_rate}


def substep_convergence(
    params: VehicleParams = DEFAULT_VEHICLE,
    sets=("train", "interp", "extrap"),
    fine_dt_s: float | None = None,
    start_pose: str = EnvConfig().start_pose,
) -> dict:
    """Straight full-speed short-axis climbs over whole sets, from the environment's start pose, at the
    physics sub-step and at half of it:
    the fraction of scenarios whose outcome (escaped or not) flips, and the RMS change of the highest
    climb over the scenarios neither run escapes (where the climb height is the outcome)."""
    fine_dt_s = 0.5 * params.physics_dt_s if fine_dt_s is None else fine_dt_s
    scenarios = [s for name in sets for s in scenario_set(name)]
    coarse = straight_climbs(params, scenarios, start_pose=start_pose)
    fine = straight_climbs(params.replace(physics_dt_s=fine_dt_s), scenarios, start_pose=start_pose)
    flipped = [c["id"] for c, f in zip(coarse, fine, strict=True) if c["escaped"] != f["escaped"]]
    stuck = [(c, f) for c, f in zip(coarse, fine, strict=True) if not (c["escaped"] or f["escaped"])]
    climb_rms = (
        float(np.sqrt(np.mean([(c["max_climb_m"] - f["max_climb_m"]) ** 2 for c, f in stuck])))
        if stuck
        else 0.0
    )
    return {
        "physics_dt_s": [params.physics_dt_s, fine_dt_s],
        "scenarios": len(scenarios),
        "escapes": [sum(c["escaped"] for c in coarse), sum(f["escaped"] for f in fine)],
        "flipped_fraction": len(flipped) / len(scenarios),
        "flipped": flipped,
        "climb_height_rms_change_m": round(climb_rms, 4),
    }
