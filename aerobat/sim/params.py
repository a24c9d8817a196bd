"""Airframe parameters of the simulated X-Cell .60-class aerobatic helicopter.

Every physical constant of the world lives here as a field of the frozen
dataclass :class:`Airframe`; each field carries ``metadata`` with its SI unit
and its source. Sources:

* **G2001** — V. Gavrilets, B. Mettler, E. Feron, "Nonlinear model for a
  small-size acrobatic helicopter", AIAA GNC Conference 2001 (AIAA-2001-4333),
  X-Cell .60 parameter table; values as transcribed in the project's
  ``design/NOTES.md`` §1 (not re-checked against the PDF here).
* **G2003** — V. Gavrilets, "Autonomous aerobatic maneuvering of miniature
  helicopters", PhD thesis, MIT 2003 (same model and airframe).
* **recalled** — a parameter of Gavrilets' model whose value is not in NOTES.md;
  we give the value as we recall it and mark it unverified.
* **aerobat choice** — a value we chose ourselves where the sources above are
  silent or where we tuned it to reproduce a published validation point; the
  reason is stated in the field's metadata.

:func:`pack` flattens an :class:`Airframe` into the float64 vector ``p`` (P,)
read by the Numba kernels; the ``P_*`` integer constants are its indices
(fields first, then a few derived quantities, see ``P_MR_SIGMA`` …).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from aerobat.geometry import GRAVITY

G2001 = "Gavrilets et al. 2001 (via NOTES.md)"
G2003 = "Gavrilets 2003 thesis"
G2001_RECALLED = "value as we recall it from Gavrilets et al. 2001; not in NOTES.md, unverified"


def _f(default: float, unit: str, source: str):
    return field(default=default, metadata={"unit": unit, "source": source})


@dataclass(frozen=True)
class Airframe:
    """Physical parameters of the simulated helicopter (SI units, radians).

    Frames: body x forward, y right, z down; lever arms are measured from the
    centre of gravity (CG), "aft" along −x, "above" along −z.  See each
    field's ``metadata`` (``dataclasses.fields(Airframe)``) for unit and source.
    """

    # --- rigid body ---------------------------------------------------------
    mass: float = _f(8.2, "kg", G2001)
    ixx: float = _f(0.18, "kg m^2", G2001)
    iyy: float = _f(0.34, "kg m^2", G2001)
    izz: float = _f(0.28, "kg m^2", G2001)
    gravity: float = _f(GRAVITY, "m/s^2", "aerobat.geometry.GRAVITY (NED +z)")
    rho: float = _f(1.225, "kg/m^3", "aerobat choice: ISA sea-level air density")

    # --- main rotor ---------------------------------------------------------
    mr_radius: float = _f(0.775, "m", G2001)
    mr_blades: float = _f(2.0, "-", G2001)
    mr_chord: float = _f(0.058, "m", G2001)
    mr_lift_slope: float = _f(5.5, "1/rad", G2001)
    mr_cd0: float = _f(0.024, "-", G2001)
    mr_k_beta: float = _f(54.0, "N m/rad", G2001 + ": hub torsional stiffness")
    mr_hub_height: float = _f(0.235, "m", G2001 + ": hub above CG")
    mr_wake_eta: float = _f(
        1.0, "-",
        "aerobat choice (tuned): momentum-theory wake efficiency; the ideal wake 1.0 "
        "reproduces the published hover torque 6.3 N m (0.9 would give 6.47 N m)")
    mr_flybar_lock: float = _f(
        0.96, "-",
        "aerobat choice: stabiliser-bar Lock number gamma_fb in tau = 16/(gamma_fb Omega); "
        "0.96 gives tau = 0.100 s at 167 rad/s (G2001: tau about 0.1 s)")
    mr_a_lon: float = _f(4.2, "rad/rad", "lon. cyclic to flapping gain A_lon; " + G2001_RECALLED)
    mr_b_lat: float = _f(4.2, "rad/rad", "lat. cyclic to flapping gain B_lat; " + G2001_RECALLED)
    mr_k_mu: float = _f(0.2, "-", "scaling of flapping response to speed K_mu; " + G2001_RECALLED)
    rotor_inertia: float = _f(
        0.085, "kg m^2",
        "aerobat choice: blades+flybar+hub (~0.06) plus engine/clutch reflected "
        "through the 9:1 gear (~0.025) about the main shaft")

    # --- controls: stick/servo -> blade pitch maps --------------------------
    coll_max: float = _f(
        math.radians(12.0), "rad",
        "aerobat choice: symmetric 3D collective range +-12 deg (brief); pitch = "
        "coll_offset + coll_max * servo")
    coll_offset: float = _f(0.0, "rad", "aerobat choice: symmetric 3D set-up")
    cyc_max: float = _f(
        math.radians(8.0), "rad",
        "aerobat choice: cyclic (swash-plate) pitch at full stick; with A_lon = 4.2 it "
        "gives a steady roll/pitch rate near 6 rad/s (continuous flips > 300 deg/s)")
    tr_pitch_offset: float = _f(
        0.15, "rad", "aerobat choice: tail pitch at centred tail servo (near hover need)")
    tr_pitch_span: float = _f(
        0.30, "rad", "aerobat choice: tail pitch change for full tail servo travel")

    # --- servos (normalised travel [-1, 1]) ----------------------------------
    servo_tau: float = _f(
        0.035, "s", "aerobat choice: first-order lag of the swash-plate servos")
    servo_rate: float = _f(
        12.0, "1/s", "aerobat choice: rate limit, normalised travel per s (60 deg/0.11 s)")
    tail_servo_tau: float = _f(
        0.02, "s", "aerobat choice: fast digital tail servo lag")
    tail_servo_rate: float = _f(
        20.0, "1/s", "aerobat choice: tail servo rate limit, normalised travel per s")

    # --- tail rotor -----------------------------------------------------------
    tr_radius: float = _f(0.13, "m", G2001)
    tr_blades: float = _f(2.0, "-", G2001)
    tr_chord: float = _f(0.029, "m", G2001)
    tr_lift_slope: float = _f(5.0, "1/rad", G2001)
    tr_cd0: float = _f(0.024, "-", "aerobat choice: same profile drag as the main rotor")
    tr_gear: float = _f(4.66, "-", G2001 + ": tail/main rotor speed ratio")
    tr_arm: float = _f(0.91, "m", G2001 + ": tail rotor hub aft of CG")
    tr_height: float = _f(0.08, "m", G2001 + ": tail rotor hub above CG")
    tr_wake_eta: float = _f(1.0, "-", "aerobat choice: ideal wake, as main rotor")

    # --- fuselage and tail surfaces ------------------------------------------
    fus_sx: float = _f(0.1, "m^2", G2001 + ": fuselage frontal drag area")
    fus_sy: float = _f(0.22, "m^2", G2001 + ": fuselage side drag area")
    fus_sz: float = _f(0.15, "m^2", G2001 + ": fuselage vertical drag area")
    ht_area: float = _f(0.01, "m^2", G2001 + ": horizontal stabiliser area")
    ht_arm: float = _f(0.71, "m", G2001 + ": horizontal stabiliser aft of CG")
    ht_lift_slope: float = _f(
        3.0, "1/rad", "aerobat choice: typical low-aspect-ratio plate")
    vf_area: float = _f(0.012, "m^2", G2001 + ": vertical fin area")
    vf_arm: float = _f(0.95, "m", "aerobat choice: fin just aft of the tail rotor hub")
    vf_height: float = _f(0.21, "m", "aerobat choice: fin centre of pressure above CG")
    vf_lift_slope: float = _f(
        2.0, "1/rad", "aerobat choice: typical low-aspect-ratio fin")
    vf_tr_blockage: float = _f(
        0.2, "-", "fraction of fin area in the tail-rotor wake (G2001's eps_vf^tr); "
        + G2001_RECALLED)
    surf_stall: float = _f(
        math.radians(20.0), "rad", "aerobat choice: stall angle of stabiliser and fin")
    surf_cn90: float = _f(
        1.2, "-", "aerobat choice: flat-plate normal-force coefficient at 90 deg")
    wake_sharpness: float = _f(
        0.05, "m", "aerobat choice: width of the smooth in-wake/out-of-wake transition")

    # --- engine and governor --------------------------------------------------
    eng_power_max: float = _f(2000.0, "W", G2001 + ": engine about 2 kW")
    eng_torque_max: float = _f(
        20.0, "N m",
        "aerobat choice: cap on engine torque at the main shaft at low rotor speed")
    gov_omega: float = _f(167.0, "rad/s", G2001 + ": nominal rotor speed 1600 rpm")
    gov_kp: float = _f(0.03, "1/(rad/s)", "aerobat choice: governor proportional gain")
    gov_ki: float = _f(0.05, "1/rad", "aerobat choice: governor integral gain")
    thr_base: float = _f(
        0.35, "-", "aerobat choice: throttle curve value at zero collective (V-curve)")
    thr_coll: float = _f(
        0.40, "-", "aerobat choice: throttle curve slope per |collective servo|")

    # --- heading-hold yaw-rate gyro ------------------------------------------
    gyro_rate_max: float = _f(
        5.0, "rad/s", "aerobat choice: yaw rate commanded by full tail stick")
    gyro_kp: float = _f(0.2, "1/(rad/s)", "aerobat choice: gyro proportional gain")
    gyro_ki: float = _f(0.6, "1/rad", "aerobat choice: gyro integral (heading-hold) gain")

    # --- switches (tests / special flights) ----------------------------------
    aero_on: float = _f(
        1.0, "-", "aerobat choice: 0 switches every aerodynamic force and moment off "
        "(pure rigid body under gravity; used by the conservation tests)")
    engine_on: float = _f(1.0, "-", "aerobat choice: 0 = engine off (autorotation/tests)")

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"Airframe.{f.name}: must be a finite number, got {v!r}")
        for name in ("mass", "ixx", "iyy", "izz", "rho", "mr_radius", "mr_chord",
                     "tr_radius", "tr_chord", "rotor_inertia", "servo_tau", "servo_rate",
                     "tail_servo_tau", "tail_servo_rate", "tr_gear", "gov_omega",
                     "mr_flybar_lock", "mr_blades", "tr_blades"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"Airframe.{name}: must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < self.surf_stall < math.pi / 2:
            raise ValueError("Airframe.surf_stall: must be in (0, pi/2)")

    def replace(self, **changes) -> Airframe:
        """Copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


XCELL60 = Airframe()
"""The default airframe: X-Cell .60 after Gavrilets et al. (2001)."""

# ---- indices of the packed vector (fields in declaration order) -------------
P_MASS = 0
P_IXX = 1
P_IYY = 2
P_IZZ = 3
P_GRAVITY = 4
P_RHO = 5
P_MR_RADIUS = 6
P_MR_BLADES = 7
P_MR_CHORD = 8
P_MR_LIFT_SLOPE = 9
P_MR_CD0 = 10
P_MR_K_BETA = 11
P_MR_HUB_HEIGHT = 12
P_MR_WAKE_ETA = 13
P_MR_FLYBAR_LOCK = 14
P_MR_A_LON = 15
P_MR_B_LAT = 16
P_MR_K_MU = 17
P_ROTOR_INERTIA = 18
P_COLL_MAX = 19
P_COLL_OFFSET = 20
P_CYC_MAX = 21
P_TR_PITCH_OFFSET = 22
P_TR_PITCH_SPAN = 23
P_SERVO_TAU = 24
P_SERVO_RATE = 25
P_TAIL_SERVO_TAU = 26
P_TAIL_SERVO_RATE = 27
P_TR_RADIUS = 28
P_TR_BLADES = 29
P_TR_CHORD = 30
P_TR_LIFT_SLOPE = 31
P_TR_CD0 = 32
P_TR_GEAR = 33
P_TR_ARM = 34
P_TR_HEIGHT = 35
P_TR_WAKE_ETA = 36
P_FUS_SX = 37
P_FUS_SY = 38
P_FUS_SZ = 39
P_HT_AREA = 40
P_HT_ARM = 41
P_HT_LIFT_SLOPE = 42
P_VF_AREA = 43
P_VF_ARM = 44
P_VF_HEIGHT = 45
P_VF_LIFT_SLOPE = 46
P_VF_TR_BLOCKAGE = 47
P_SURF_STALL = 48
P_SURF_CN90 = 49
P_WAKE_SHARPNESS = 50
P_ENG_POWER_MAX = 51
P_ENG_TORQUE_MAX = 52
P_GOV_OMEGA = 53
P_GOV_KP = 54
P_GOV_KI = 55
P_THR_BASE = 56
P_THR_COLL = 57
P_GYRO_RATE_MAX = 58
P_GYRO_KP = 59
P_GYRO_KI = 60
P_AERO_ON = 61
P_ENGINE_ON = 62
N_FIELDS = 63
# derived quantities appended by pack()
P_MR_SIGMA = 63       # main rotor solidity b c / (pi R)
P_MR_AREA = 64        # main rotor disc area pi R^2, m^2
P_TR_SIGMA = 65       # tail rotor solidity
P_TR_AREA = 66        # tail rotor disc area, m^2
P_SURF_TAN_STALL = 67  # tan(stall angle)
P_SURF_SIN_STALL = 68  # sin(stall angle)
P_SURF_CN_STALL = 69   # placeholder (multiplied by the lift slope in the kernel): sin*cos
NP = 70
"""Length of the packed parameter vector."""

_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Airframe))
if len(_FIELD_NAMES) != N_FIELDS or globals()["P_ENGINE_ON"] != _FIELD_NAMES.index("engine_on"):
    raise ImportError("aerobat.sim.params: P_* indices out of sync with Airframe fields")
for _i, _n in enumerate(_FIELD_NAMES):
    if globals()["P_" + _n.upper()] != _i:
        raise ImportError(f"aerobat.sim.params: index of Airframe.{_n} is out of sync")


def pack(airframe: Airframe = XCELL60) -> np.ndarray:
    """Float64 parameter vector ``p`` (NP,) for the Numba kernels (indices ``P_*``)."""
    if not isinstance(airframe, Airframe):
        raise ValueError(f"airframe: expected an Airframe, got {type(airframe).__name__}")
    p = np.empty(NP)
    for i, n in enumerate(_FIELD_NAMES):
        p[i] = float(getattr(airframe, n))
    a = airframe
    p[P_MR_SIGMA] = a.mr_blades * a.mr_chord / (math.pi * a.mr_radius)
    p[P_MR_AREA] = math.pi * a.mr_radius**2
    p[P_TR_SIGMA] = a.tr_blades * a.tr_chord / (math.pi * a.tr_radius)
    p[P_TR_AREA] = math.pi * a.tr_radius**2
    p[P_SURF_TAN_STALL] = math.tan(a.surf_stall)
    p[P_SURF_SIN_STALL] = math.sin(a.surf_stall)
    p[P_SURF_CN_STALL] = math.sin(a.surf_stall) * math.cos(a.surf_stall)
    return p


def parameter_table(airframe: Airframe = XCELL60) -> list[tuple[str, float, str, str]]:
    """Rows ``(name, value, unit, source)`` for documentation."""
    return [(f.name, float(getattr(airframe, f.name)), f.metadata["unit"], f.metadata["source"])
            for f in dataclasses.fields(airframe)]
