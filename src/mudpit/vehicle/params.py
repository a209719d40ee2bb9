"""Every vehicle parameter the paper does not give, with its unit and the reason for its value.

The paper's own numbers (Tables 1-3) live in :mod:`mudpit.tables` and are read from there; this module
derives the two-body model from them and adds what a multibody model needs beyond them. A
:class:`VehicleParams` is frozen and hashable: it is a static argument of the jitted step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mudpit.tables import (
    DRUM,
    FRONT_FRAME,
    REAR_FRAME,
    REAR_TRACK_WIDTH_M,
    REAR_WHEEL,
    STEERING_HYDRAULICS,
)
from mudpit.terrain.interference import ARTICULATION_GROUND_CLEARANCE_M

G = 9.81  # m/s^2


@dataclass(frozen=True)
class SoilParams:
    """Bekker/Janosi-Hanamoto terramechanics of wet clay.

    Wong, *Theory of Ground Vehicles* (4th ed.), Table 2.3, "clayey soil (Thailand), 38 % moisture":
    n = 0.5, k_c = 13.19 kN/m^(n+1), k_phi = 692.15 kN/m^(n+2). With these the 14.8 t static drum load
    sinks about 9 cm and the Bekker compaction resistance is about 0.19 of the load: the soft, wet
    site of the field case (Fig. 1), where rolling resistance of 0.1-0.3 is typical.
    """

    n: float = 0.5  # sinkage exponent (-)
    k_c: float = 13.19e3  # cohesive modulus, N/m^(n+1)
    k_phi: float = 692.15e3  # frictional modulus, N/m^(n+2)
    # Lyasko (2010, J. Terramechanics 47) slip-sinkage: z(i) = z0 (1 + i)/(1 - 0.5 i), 4 z0 at full slip.
    # The extra sinkage is reached over one contact length of wheel travel or of slipping surface
    # (the wheel "digs" as fast as its tread moves soil).
    dig_length_m: float = 0.4  # ~ the drum's contact length sqrt(D z0) = sqrt(1.6 x 0.09)
    # Elastic unload/reload (the rut map, mudpit.vehicle.soil): Wong's repetitive-loading law, a linear
    # line p = p_u - k_u (z_u - z) below the deepest sinkage z_u with k_u = k_0 + A_u z_u (Wong, *Theory
    # of Ground Vehicles*, Sec. 2.3, response to repetitive normal loading; his table gives k_0 = 0 and
    # A_u of 86,000-503,000 kN/m^4 for sands, loams and snow; this is the North Gower clayey loam's,
    # the wettest clayey soil listed; values quoted from memory, not checked against a copy of the
    # book). It is Chrono SCM's elastic_K (Pa/m, "must be larger than Kphi") made to grow with the rut:
    # at the 9 cm static sinkage k_u = 12 MPa/m, ten times the virgin tangent dp/dz there, so a wheel
    # lifts 1.4 cm of elastic rebound off a rut it made. A calibration knob over the table's span,
    # [86e6, 503e6] N/m^4: how stiffly a rut carries the wheel that re-travels it.
    unload_modulus_au: float = 135.0e6  # A_u, N/m^4
    # Bulldozing (Wong's R_b, contact.bulldozing_resistance): the strength and weight of the same clay.
    # Wong, Table 2.3, clayey soil (Thailand) 38 % moisture, beside the moduli above: c = 4.14 kPa,
    # phi = 13 deg (quoted from memory with them).
    cohesion_pa: float = 4.14e3
    friction_angle_deg: float = 13.0
    # Unit weight of a wet clay: saturated clays weigh 16-20 kN/m^3 (any soil-mechanics text, e.g. Das,
    # *Principles of Geotechnical Engineering*, typical unit weights); Table 2.3 gives none.
    unit_weight_npm3: float = 18.0e3
    # Terzaghi's bearing-capacity factors at phi = 13 deg (general shear), which Wong's passive-earth
    # coefficients use: N_c = (N_q - 1) cot phi = 11.41 from Terzaghi's closed form of N_q (checked in
    # the tests); N_gamma has no closed form, 1.16 as tabulated (Kumbhojkar 1993, in Das, *Principles of
    # Foundation Engineering*, Terzaghi's factors).
    bearing_nc: float = 11.41
    bearing_ngamma: float = 1.16
    # Vertical damping of the soil contact, as a fraction of critical for the machine on flat ground:
    # wet clay is strongly dissipative (plastic); 0.5 keeps settling quick and free of bounce.
    damping_ratio: float = 0.5
    # Calibration knobs (defaults: the literature clay above, unchanged).
    # Factor on both moduli, range [0.5, 2]. With n = 0.5 the static sinkage goes as 1/moduli_scale, so
    # the range spans a 4.5-18 cm static drum sinkage and (Bekker, 0.8 sqrt(z0/D)) a rolling
    # resistance of 0.13-0.27 of the load: firm-wet to very soft clay sites.
    moduli_scale: float = 1.0
    # Optional monotone link between adhesion and soil strength: wetter clay is both more slippery and
    # softer (moisture lowers cohesion, friction angle and the Bekker moduli together; Wong, Ch. 2).
    # The moduli under a slice are scaled by (mu_eff / mu_reference)^mu_softening_exponent; 0 turns the
    # link off (default). Range [0, 2]: at 2, mu_eff 0.37 / 0.68 gives 0.51x / 1.71x the moduli of
    # mu_reference, the middle adhesion level of Tables 7-8.
    mu_softening_exponent: float = 0.0
    mu_reference: float = 0.52
    # Wetter toward the pit bottom: water collects there (the adhesion field of the scenarios falls
    # with depth for the same reason), and the Bekker moduli of a clay or loam fall several-fold for a
    # few points more moisture (Wong, *Theory of Ground Vehicles*, Table 2.3: the same soils at two
    # moisture contents, e.g. the sandy loam of Hanamoto at 26 / 32 %, k_phi 141 / 52 kN/m^(n+2), or
    # the WES lean clay at 22 / 32 %, 1725 / 120; these pairs are quoted from memory and have not been
    # checked against a copy of the book).
    # The moduli under a slice are scaled by bottom_moduli_ratio^f, f = depth of its ground point below
    # the rim / pit depth (0 on the rim, 1 at the bottom): geometric in depth, because moisture moves
    # the moduli by factors. 1 turns it off (default). Range [0.25, 1]: down to a 4x softer bottom.
    bottom_moduli_ratio: float = 1.0

    def __post_init__(self):
        if not self.n > 0.0 or not self.k_c >= 0.0 or not self.k_phi > 0.0:
            raise ValueError(f"soil moduli must be positive (n, k_phi > 0, k_c >= 0), got {self}")
        if not 0.5 <= self.moduli_scale <= 2.0:
            raise ValueError(
                f"soil.moduli_scale must lie in its physical range [0.5, 2], got {self.moduli_scale}"
            )
        if not 0.0 <= self.mu_softening_exponent <= 2.0:
            raise ValueError(
                f"soil.mu_softening_exponent must lie in [0, 2], got {self.mu_softening_exponent}"
            )
        if not 0.25 <= self.bottom_moduli_ratio <= 1.0:
            raise ValueError(
                f"soil.bottom_moduli_ratio must lie in [0.25, 1], got {self.bottom_moduli_ratio}"
            )
        if not 86.0e6 <= self.unload_modulus_au <= 503.0e6:
            raise ValueError(
                "soil.unload_modulus_au must lie in Wong's span [86e6, 503e6] N/m^4, "
                f"got {self.unload_modulus_au}"
            )
        for name in ("cohesion_pa", "unit_weight_npm3", "bearing_nc", "bearing_ngamma"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"soil.{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 < self.friction_angle_deg < 90.0:
            raise ValueError(f"soil.friction_angle_deg must lie in (0, 90), got {self.friction_angle_deg}")
        if not self.mu_reference > 0.0:
            raise ValueError(f"soil.mu_reference must be positive, got {self.mu_reference}")


@dataclass(frozen=True)
class RigidGroundParams:
    """Contact when the mud model is off: an elastic, Coulomb-friction ground (validation check 6)."""

    drum_stiffness_npm: float = 8.0e6  # steel drum on compacted soil, whole drum (N/m)
    tyre_stiffness_npm: float = 1.2e6  # 23.1-26 class earthmover tyre, per tyre (N/m)
    damping_ratio: float = 0.5
    rolling_resistance: float = 0.02  # steel drum / tyre on firm ground (-)


@dataclass(frozen=True)
class TractionParams:
    """Tangential contact force: saturating in the combined slip, bounded by the friction circle.

    The friction limit is mu_eff F_n with mu_eff the paper's adhesion coefficient, read from the
    scenario's adhesion map (Section 2.3), not the clay's own shear strength c A + W tan(phi)
    (Janosi-Hanamoto with Mohr-Coulomb): the paper specifies its terrains by adhesion, so adhesion is
    what sets traction here. The soil moduli (:class:`SoilParams`) set sinkage and motion resistance only.
    """

    # F = mu_eff F_n (1 - exp(-s / s0)). Janosi-Hanamoto shear with K ~ 2.5 cm over a ~0.4 m contact
    # reaches 63 % of its limit near 10 % slip.
    slip_scale: float = 0.1
    # Speed below which slip is measured against this speed instead (regularises v -> 0); also sets
    # how quickly friction holds a machine at rest (creep ~ F / (mu F_n / (s0 v_eps))).
    v_eps_mps: float = 0.3
    # Motion resistance (and bulldozing) is a reaction up to its magnitude R, set-valued at rest: the
    # force -R v / max(|v|, v_stick), implicit in the velocity update, is that set-valued law regularised
    # below v_stick (Karnopp's stick band as a stiff implicit damper R / v_stick; contact.stick_damping).
    # A slice held by a force F < R creeps at most v_stick F / R, and above v_stick the law is exactly
    # -R sign(v). 0.5 mm/s keeps a stalled machine's creep under 0.5 mm/s (5 mm over 10 s, far below a
    # map cell); the breakaway delay it costs grows only with ln(1 / v_stick). Not a fit: any value well
    # under the speeds the manoeuvres care about gives the same motion.
    stick_speed_mps: float = 5.0e-4


@dataclass(frozen=True)
class DriveParams:
    """Hydrostatic drive: drum motor and one motor per rear wheel, each with a speed loop."""

    # Torque limits from the relief pressure, as a fraction of each drive's static axle load times its
    # radius: 0.45 gives a maximum tractive effort of 0.45 of the weight, what the 45 % rated gradeability
    # of 20-t single-drum rollers (40-50 %, on firm ground with rolling resistance ~0.03) needs.
    # Calibration range [0.30, 0.60]: rated gradeabilities of this class run from about 30 % to 60 %.
    tractive_fraction: float = 0.45
    # Share of the total torque-limited tractive effort (tractive_fraction x weight) carried by the drum
    # drive; the rest is split evenly between the rear wheels. None (default): each drive in proportion
    # to its static axle load (0.65 to the drum), i.e. every drive at tractive_fraction of its own load.
    # Calibration range [0.25, 0.75]: the split is set by the motors' displacements, and both drives of
    # these machines are sized to move it alone on firm ground.
    drum_torque_share: float | None = None
    # Speed-loop gain: the torque limit is reached at 0.1 m/s of rolling-speed error, i.e. the drive
    # behaves like the stiff flow-controlled hydrostatic circuit it is.
    speed_error_at_limit_mps: float = 0.1
    # Pump swash-plate slew: the drive speed reference moves at most this fast (m/s^2); hydrostatic
    # pumps need 1.5-2 s from neutral to full stroke.
    reference_slew_mps2: float = 1.0
    # Spin inertias about the axles (kg m^2): drum shell carries ~70 % of its mass at the radius; the
    # rear wheel includes the reduction gear and motor reflected through it (doubling the bare wheel).
    drum_spin_inertia: float = 0.7 * DRUM.mass_kg * DRUM.radius_m**2
    wheel_spin_inertia: float = 2.0 * 0.7 * REAR_WHEEL.mass_kg * REAR_WHEEL.radius_m**2
    # Electronic differential: each drive's speed reference follows articulated-vehicle kinematics, so
    # turning does not make the motors fight each other (as flow dividers do on real machines).
    kinematic_speed_split: bool = True

    def __post_init__(self):
        if not 0.30 <= self.tractive_fraction <= 0.60:
            raise ValueError(
                f"drive.tractive_fraction must lie in its range [0.30, 0.60], got {self.tractive_fraction}"
            )
        if self.drum_torque_share is not None and not 0.25 <= self.drum_torque_share <= 0.75:
            raise ValueError(
                f"drive.drum_torque_share must be None or lie in [0.25, 0.75], got {self.drum_torque_share}"
            )


@dataclass(frozen=True)
class SteeringParams:
    """Hydraulic articulation steering (Table 2 plus what it leaves open)."""

    supply_pressure_pa: float = STEERING_HYDRAULICS.inlet_pressure_pa  # Table 2: 20 MPa
    relief_pressure_pa: float = 22.0e6  # cross-port shock valves ~10 % above supply
    tank_pressure_pa: float = 0.3e6  # return-line back pressure
    bore_m: float = STEERING_HYDRAULICS.cylinder_bore_m
    rod_m: float = STEERING_HYDRAULICS.rod_diameter_m
    rod_travel_m: float = STEERING_HYDRAULICS.rod_travel_m
    line_diameter_m: float = STEERING_HYDRAULICS.line_inner_diameter_m
    line_length_m: float = 3.0  # valve to cylinders, each side
    dead_stroke_m: float = 0.005  # end-of-stroke dead volume of each chamber, as stroke of the bore
    # Effective bulk modulus of oil plus hoses (pure oil 1.6 GPa; rubber hoses and entrained air
    # bring a mobile circuit to ~0.7 GPa).
    bulk_modulus_pa: float = 0.7e9
    oil_density: float = 860.0  # kg/m^3, ISO VG 46
    discharge_coefficient: float = 0.7
    # Valve port area at full spool stroke: ~57 L/min at an 8 MPa drop, a steering valve of this class;
    # with 2.6 L/rad of line displacement that is ~20 deg/s of articulation (lock to lock in ~4 s).
    valve_area_max_m2: float = 1.0e-5
    spool_time_constant_s: float = 0.05  # proportional valve first-order lag
    # Laminar transition pressure of the orifice law (removes the infinite gain of sqrt at dp -> 0).
    orifice_transition_pa: float = 0.2e6
    relief_conductance: float = 5.0e-10  # m^3/s per Pa above relief
    # Valve servo: spool command = gain x articulation error, saturating at full stroke at 5 deg error.
    servo_gain_per_rad: float = 1.0 / np.deg2rad(5.0)
    # Cylinder anchor points in the joint frame (m): front anchors 0.15 m ahead and 0.15 m to each side,
    # rear anchors 0.55 m behind and 0.80 m to each side. Found by a search for the layout with the
    # most uniform moment arm (0.17-0.21 m) whose stroke over +-38 deg fits the 265 mm rod travel of
    # Table 2 with a closed length >= 0.8 m (a 455 mm-stroke cylinder cannot be shorter).
    front_anchor_m: float = 0.15
    front_anchor_lateral_m: float = 0.15
    rear_anchor_m: float = 0.55
    rear_anchor_lateral_m: float = 0.80
    # Articulation limit: +-38 deg, a common articulation angle of 20-t single-drum rollers.
    articulation_limit_rad: float = np.deg2rad(38.0)
    # Steering ratio: the paper's +-1500 deg steering-wheel sweep maps onto full lock.
    steering_wheel_max_deg: float = 1500.0
    stop_stiffness_nm_per_rad: float = 5.0e6
    stop_damping_nms_per_rad: float = 2.0e5
    # Friction in the articulation pins (N m s/rad): a small viscous term that damps the lock mode.
    joint_damping_nms_per_rad: float = 2.0e4

    @property
    def head_area_m2(self) -> float:
        return 0.25 * np.pi * self.bore_m**2

    @property
    def rod_side_area_m2(self) -> float:
        return 0.25 * np.pi * (self.bore_m**2 - self.rod_m**2)

    @property
    def line_volume_m3(self) -> float:
        return 0.25 * np.pi * self.line_diameter_m**2 * self.line_length_m


@dataclass(frozen=True)
class OscillationParams:
    """Passive oscillation (roll) joint between the frames."""

    limit_rad: float = np.deg2rad(10.0)  # +-10 deg, typical of articulated rollers
    stop_stiffness_nm_per_rad: float = 5.0e6
    stop_damping_nms_per_rad: float = 2.0e5
    damping_nms_per_rad: float = 1.0e4  # bearing friction


def _composite(parts):
    """Mass, CG and inertia about the CG (body axes) of rigidly joined parts.

    parts: (mass, cg (3,), inertia_diag (3,)) with cg in the joint frame (x forward, y left, z up,
    origin on the ground under the articulation joint).
    """
    m = sum(p[0] for p in parts)
    cg = sum(p[0] * np.asarray(p[1], float) for p in parts) / m
    inertia = np.zeros((3, 3))
    for mass, c, i_diag in parts:
        r = np.asarray(c, float) - cg
        inertia += np.diag(i_diag) + mass * (r @ r * np.eye(3) - np.outer(r, r))
    return m, cg, inertia


@dataclass(frozen=True)
class VehicleParams:
    """The two-body roller: front body (frame + drum) and rear body (frame + two wheels).

    Geometry in the joint frame: origin on flat ground directly under the articulation joint, x forward
    along the machine, y left, z up. Drum and wheels are lumped into their frames for the body dynamics
    and carry their own spin degrees of freedom.
    """

    soil: SoilParams = field(default_factory=SoilParams)
    rigid: RigidGroundParams = field(default_factory=RigidGroundParams)
    traction: TractionParams = field(default_factory=TractionParams)
    drive: DriveParams = field(default_factory=DriveParams)
    steering: SteeringParams = field(default_factory=SteeringParams)
    oscillation: OscillationParams = field(default_factory=OscillationParams)
    mud: bool = True  # False: rigid ground with Coulomb friction (validation check 6)
    # Articulation/oscillation joint height (m). Not in the paper: the hitch plates sit at about axle
    # height (0.75-0.80 m); the joint's underside is ARTICULATION_GROUND_CLEARANCE_M.
    joint_height_m: float = 0.75
    drum_slices: int = 8  # at least 8 slices across the 2.13 m drum (docs/design.md §3)
    tyre_slices: int = 3  # points across each 0.595 m tyre
    # Nominal contact-patch lengths for the area-weighted adhesion (m): sqrt(D z0) at static sinkage.
    drum_patch_length_m: float = 0.38
    tyre_patch_length_m: float = 0.36
    # Physics sub-step. The stiff parts (wheel spins against the slip law and speed loops, line
    # pressures) are integrated linearly-implicitly; the fastest explicit mode left is the friction
    # "damping" mu F_n / (s0 v_eps m) ~ 170 1/s, so 10 ms is stable, and tests check that halving it
    # changes a manoeuvre by less than a few per cent.
    physics_dt_s: float = 0.01
    control_dt_s: float = 0.1  # one control step of the MDP

    def __post_init__(self):
        if self.drum_slices < 8:
            raise ValueError(f"drum_slices must be >= 8 (docs/design.md §3), got {self.drum_slices}")
        if self.tyre_slices < 1:
            raise ValueError(f"tyre_slices must be >= 1, got {self.tyre_slices}")
        if not (0.0 < self.physics_dt_s <= 0.02):
            raise ValueError(f"physics_dt_s must lie in (0, 0.02] s, got {self.physics_dt_s}")
        ratio = self.control_dt_s / self.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError("control_dt_s must be a whole number of physics_dt_s sub-steps")

    def replace(self, **changes) -> VehicleParams:
        """A copy with some fields changed; unknown names are refused with the valid ones listed."""
        valid = {f.name for f in dataclasses.fields(self)}
        unknown = set(changes) - valid
        if unknown:
            raise ValueError(f"unknown vehicle parameter(s) {sorted(unknown)}; valid: {sorted(valid)}")
        return dataclasses.replace(self, **changes)

    @property
    def substeps(self) -> int:
        return round(self.control_dt_s / self.physics_dt_s)

    # ----- the two bodies, from Tables 1 and 3 ---------------------------------------------------------
    @property
    def front_body(self):
        """(mass kg, CG (3,), inertia about CG (3, 3)) of front frame + drum, joint frame."""
        r, w, m = DRUM.radius_m, DRUM.width_m, DRUM.mass_kg
        # Drum: shell-like; transverse inertia m (0.35 R^2 + W^2/12) (70 % of the mass at R gives
        # 0.35 R^2 about a diameter); the spin inertia is its own DOF, so it is left out about y.
        drum_i = (m * (0.35 * r**2 + w**2 / 12.0), 0.0, m * (0.35 * r**2 + w**2 / 12.0))
        frame = FRONT_FRAME
        return _composite(
            [
                (
                    frame.mass_kg,
                    (frame.cg_longitudinal_m, frame.cg_lateral_m, frame.cg_height_m),
                    (frame.inertia_xx_kgm2, frame.inertia_yy_kgm2, frame.inertia_zz_kgm2),
                ),
                (m, (DRUM.cg_longitudinal_m, DRUM.cg_lateral_m, DRUM.cg_height_m), drum_i),
            ]
        )

    @property
    def rear_body(self):
        """(mass kg, CG (3,), inertia about CG (3, 3)) of rear frame + both rear wheels, joint frame."""
        frame, wh = REAR_FRAME, REAR_WHEEL
        r, w, m = wh.radius_m, wh.width_m, wh.mass_kg
        wheel_i = (m * (0.35 * r**2 + w**2 / 12.0), 0.0, m * (0.35 * r**2 + w**2 / 12.0))
        half = 0.5 * REAR_TRACK_WIDTH_M
        return _composite(
            [
                (
                    frame.mass_kg,
                    (-frame.cg_longitudinal_m, frame.cg_lateral_m, frame.cg_height_m),
                    (frame.inertia_xx_kgm2, frame.inertia_yy_kgm2, frame.inertia_zz_kgm2),
                ),
                (m, (-wh.cg_longitudinal_m, half, wh.cg_height_m), wheel_i),
                (m, (-wh.cg_longitudinal_m, -half, wh.cg_height_m), wheel_i),
            ]
        )

    @property
    def drum_centre(self) -> np.ndarray:
        return np.array([DRUM.cg_longitudinal_m, 0.0, DRUM.radius_m])

    @property
    def rear_wheel_centres(self) -> np.ndarray:
        half = 0.5 * REAR_TRACK_WIDTH_M
        x = -REAR_WHEEL.cg_longitudinal_m
        return np.array([[x, half, REAR_WHEEL.radius_m], [x, -half, REAR_WHEEL.radius_m]])

    @property
    def joint(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.joint_height_m])

    @property
    def joint_clearance_m(self) -> float:
        return ARTICULATION_GROUND_CLEARANCE_M
