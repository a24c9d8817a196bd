"""Continuous-time dynamics of the simulated helicopter: ``dxf/dt = f(xf, u, wind, p)``.

Nonlinear model after Gavrilets, Mettler & Feron (AIAA GNC 2001) / Gavrilets
(MIT thesis 2003) for an X-Cell .60; parameters in :mod:`aerobat.sim.params`,
state layout in :mod:`aerobat.sim.state`, equations summarised in
``docs/world.md``.

Frames and signs
----------------
World NED, body x forward / y right / z down, quaternion body->world
(:mod:`aerobat.geometry`).  Sticks ``u`` (4,) are normalised to [-1, 1] and
clipped: ``u = [lateral cyclic, longitudinal cyclic, tail (yaw-rate command),
collective]``.  **Every positive stick produces a positive body rate or
upward thrust**:

* ``+u1`` tilts the rotor disc right (b1 > 0) -> rolls right (p > 0);
* ``+u2`` tilts the rotor disc aft (a1 > 0) -> pitches nose up (q > 0);
  (a pilot pushing the stick forward therefore gives ``u2 < 0``);
* ``+u3`` commands a positive (nose-right) yaw rate ``r_cmd = gyro_rate_max * u3``
  to the heading-hold gyro, which drives the tail servo;
* ``+u4`` raises collective pitch -> more thrust along body −z ("up" for the
  upright helicopter); ``u4 < 0`` gives negative thrust (inverted flight).

The main rotor turns clockwise seen from above (spin vector +z_body), so the
drive-train reaction yaws the nose left and the tail rotor pushes the tail to
the left (thrust along −y_body) to hold heading.  Wind ``wind_w`` (3,) m/s is
the air velocity in the world frame; the air-relative velocity is
``v_w - wind_w``.

Model elements: rigid body 6-DOF; main rotor thrust/induced velocity
(:func:`aerobat.sim.rotor.rotor_thrust`), profile+induced torque; first-order
tip-path-plane flapping with the stabiliser-bar time constant
``tau = 16/(gamma_fb Omega)``, hub spring and thrust-tilt moments; rotor speed
state driven by engine torque (power limit) under a PI governor; tail rotor
with its own inflow and a PI yaw-rate gyro; fuselage drag with rotor
downwash, horizontal stabiliser and vertical fin with stall; first-order
servos with rate and travel limits.  Omitted (documented in docs/world.md):
rotor-disc gyroscopics on the fuselage (carried by the flapping equations),
ground effect, blade stall/compressibility, dynamic inflow.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from aerobat.sim import params as P
from aerobat.sim.rotor import (
    rotor_profile_power,
    rotor_thrust_pair,
    smooth_step,
    smooth_window,
    surface_force,
)
from aerobat.sim.state import NX

# ---- indices of the diagnostics vector -----------------------------------
D_MR_THRUST = 0      # main rotor thrust along the disc normal "up", N (negative inverted)
D_MR_TORQUE = 1      # main rotor aerodynamic torque at the shaft, N m
D_MR_POWER = 2       # main rotor power, W
D_TR_THRUST = 3      # tail rotor thrust along -y_body, N
D_TR_TORQUE = 4      # tail rotor aerodynamic torque, N m
D_TR_POWER = 5       # tail rotor power, W
D_MR_INFLOW = 6      # main rotor induced velocity, m/s
D_TR_INFLOW = 7      # tail rotor induced velocity, m/s
D_A1 = 8             # longitudinal flapping, rad
D_B1 = 9             # lateral flapping, rad
D_OMEGA = 10         # rotor speed, rad/s
D_ENG_TORQUE = 11    # engine torque at the main shaft, N m
D_ENG_POWER = 12     # engine power, W
D_THROTTLE = 13      # throttle in [0, 1]
D_COLL_PITCH = 14    # main collective blade pitch, rad
D_LON_PITCH = 15     # longitudinal cyclic pitch, rad
D_LAT_PITCH = 16     # lateral cyclic pitch, rad
D_TR_PITCH = 17      # tail blade pitch, rad
D_YAW_CMD = 18       # gyro yaw-rate command, rad/s
D_FORCE = 19         # 19..21 total external force in body axes (without gravity), N
D_MOMENT = 22        # 22..24 total moment about the CG in body axes, N m
D_MR_FORCE = 25      # 25..27 main rotor force, body, N
D_TAIL_WAKE = 28     # horizontal stabiliser in-wake factor [0, 1]
D_FUS_WAKE = 29      # fuselage in-wake factor [0, 1]
ND = 30


@njit(cache=True, error_model="numpy")
def _clip1(x):
    # NaN-preserving clip to [-1, 1]
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


@njit(cache=True, error_model="numpy")
def _servo_rate(cmd, s, tau, rate):
    d = (cmd - s) / tau
    if d > rate:
        return rate
    if d < -rate:
        return -rate
    return d


@njit(cache=True, error_model="numpy")
def _eval(xf, u, wind, p, out, diag, want_diag):
    """Write dxf/dt into ``out`` (NX,); if ``want_diag`` also fill ``diag`` (ND,)."""
    # ---- unpack state ------------------------------------------------------
    qw = xf[3]
    qx = xf[4]
    qy = xf[5]
    qz = xf[6]
    vwx = xf[7]
    vwy = xf[8]
    vwz = xf[9]
    pr = xf[10]
    qr = xf[11]
    rr = xf[12]
    a1 = xf[13]
    b1 = xf[14]
    om = xf[15]
    s_lat = xf[16]
    s_lon = xf[17]
    s_tail = xf[18]
    s_coll = xf[19]
    xi_gyro = xf[20]
    xi_gov = xf[21]

    u1 = _clip1(u[0])
    u2 = _clip1(u[1])
    u3 = _clip1(u[2])
    u4 = _clip1(u[3])

    # rotation matrix body->world
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)

    # air-relative velocity in body axes
    ax = vwx - wind[0]
    ay = vwy - wind[1]
    az = vwz - wind[2]
    ua = r00 * ax + r10 * ay + r20 * az
    va = r01 * ax + r11 * ay + r21 * az
    wa = r02 * ax + r12 * ay + r22 * az

    rho = p[P.P_RHO]
    om_a = om if om > 0.0 else 0.0

    # ---- control system: gyro, governor, servos -------------------------
    r_cmd = p[P.P_GYRO_RATE_MAX] * u3
    e_r = r_cmd - rr
    g_out = p[P.P_GYRO_KP] * e_r + p[P.P_GYRO_KI] * xi_gyro
    d_xi_gyro = e_r
    if (g_out >= 1.0 and e_r > 0.0) or (g_out <= -1.0 and e_r < 0.0):
        d_xi_gyro = 0.0  # anti-windup
    tail_cmd = _clip1(g_out)

    tau_s = p[P.P_SERVO_TAU]
    rate_s = p[P.P_SERVO_RATE]
    ds_lat = _servo_rate(u1, s_lat, tau_s, rate_s)
    ds_lon = _servo_rate(u2, s_lon, tau_s, rate_s)
    ds_coll = _servo_rate(u4, s_coll, tau_s, rate_s)
    ds_tail = _servo_rate(tail_cmd, s_tail, p[P.P_TAIL_SERVO_TAU], p[P.P_TAIL_SERVO_RATE])

    th_coll = p[P.P_COLL_OFFSET] + p[P.P_COLL_MAX] * s_coll
    th_lon = p[P.P_CYC_MAX] * s_lon
    th_lat = p[P.P_CYC_MAX] * s_lat
    th_tr = p[P.P_TR_PITCH_OFFSET] + p[P.P_TR_PITCH_SPAN] * s_tail

    # ---- main rotor ---------------------------------------------------------
    R = p[P.P_MR_RADIUS]
    h_mr = p[P.P_MR_HUB_HEIGHT]
    vt = om_a * R
    vt_s = vt if vt > 1.0 else 1.0
    sa1 = math.sin(a1)
    ca1 = math.cos(a1)
    sb1 = math.sin(b1)
    cb1 = math.cos(b1)
    nx = -sa1 * cb1
    ny = sb1
    nz = -ca1 * cb1
    # hub velocity (body): v + omega x (0, 0, -h)
    uh = ua - qr * h_mr
    vh = va + pr * h_mr
    wh = wa
    v_climb = uh * nx + vh * ny + wh * nz
    v_in2 = uh * uh + vh * vh + wh * wh - v_climb * v_climb
    if v_in2 < 0.0:
        v_in2 = 0.0
    sigma = p[P.P_MR_SIGMA]
    area = p[P.P_MR_AREA]
    # tail-rotor kinematics (hub at (-l_tr, 0, -h_tr)); both inflows solved together
    l_tr = p[P.P_TR_ARM]
    h_tr = p[P.P_TR_HEIGHT]
    om_tr = p[P.P_TR_GEAR] * om_a
    vt_tr = om_tr * p[P.P_TR_RADIUS]
    ut = ua - qr * h_tr
    vtl = va - rr * l_tr + pr * h_tr
    wt = wa + qr * l_tr
    vc_tr = -vtl
    vin2_tr = ut * ut + wt * wt
    sig_tr = p[P.P_TR_SIGMA]
    area_tr = p[P.P_TR_AREA]
    t_ra, vi, tt_ra, vi_tr = rotor_thrust_pair(
        th_coll, vt, v_climb, v_in2, p[P.P_MR_LIFT_SLOPE] * sigma, p[P.P_MR_WAKE_ETA],
        th_tr, vt_tr, vc_tr, vin2_tr, p[P.P_TR_LIFT_SLOPE] * sig_tr, p[P.P_TR_WAKE_ETA])
    thrust = rho * area * t_ra
    p_mr = rho * area * (t_ra * (v_climb + vi)
                         + rotor_profile_power(vt, v_in2, sigma, p[P.P_MR_CD0]))
    om_s = om_a if om_a > 1.0 else 1.0
    q_mr = p_mr / om_s

    # ---- flapping (tip-path plane, stabiliser bar) ------------------------
    inv_tau = p[P.P_MR_FLYBAR_LOCK] * om_a / 16.0
    lam = (v_climb + vi) / vt_s
    da_dmu = 2.0 * p[P.P_MR_K_MU] * (4.0 * th_coll / 3.0 - lam)
    da1 = -qr + inv_tau * (-a1 + p[P.P_MR_A_LON] * th_lon + da_dmu * uh / vt_s)
    db1 = -pr + inv_tau * (-b1 + p[P.P_MR_B_LAT] * th_lat - da_dmu * vh / vt_s)

    # rotor H-force: in-plane profile drag of the blades, opposite to the
    # in-plane hub velocity, H = rho A sigma Cd0 / 4 * Vt * V_inplane
    kh = -0.25 * rho * area * sigma * p[P.P_MR_CD0] * vt
    fx_mr = thrust * nx + kh * (uh - v_climb * nx)
    fy_mr = thrust * ny + kh * (vh - v_climb * ny)
    fz_mr = thrust * nz + kh * (wh - v_climb * nz)
    kb = p[P.P_MR_K_BETA]
    mx = kb * b1 + h_mr * fy_mr
    my = kb * a1 - h_mr * fx_mr
    mz = 0.0

    # ---- engine and governor ----------------------------------------------
    e_om = p[P.P_GOV_OMEGA] - om
    thr_ff = p[P.P_THR_BASE] + p[P.P_THR_COLL] * abs(s_coll)
    thr = thr_ff + p[P.P_GOV_KP] * e_om + p[P.P_GOV_KI] * xi_gov
    d_xi_gov = e_om
    if thr >= 1.0:
        thr = 1.0
        if e_om > 0.0:
            d_xi_gov = 0.0
    elif thr <= 0.0:
        thr = 0.0
        if e_om < 0.0:
            d_xi_gov = 0.0
    eng_on = p[P.P_ENGINE_ON]
    if eng_on == 0.0:
        thr = 0.0
        d_xi_gov = 0.0
    q_eng = p[P.P_ENG_POWER_MAX] * thr / om_s
    q_cap = p[P.P_ENG_TORQUE_MAX] * thr
    if q_eng > q_cap:
        q_eng = q_cap
    mz -= q_eng  # drive-train reaction on the fuselage (CW rotor -> nose left)

    # ---- tail rotor -----------------------------------------------------------
    thrust_tr = rho * area_tr * tt_ra
    p_tr = rho * area_tr * (tt_ra * (vc_tr + vi_tr)
                            + rotor_profile_power(vt_tr, vin2_tr, sig_tr, p[P.P_TR_CD0]))
    om_tr_s = om_tr if om_tr > 1.0 else 1.0
    q_tr = p_tr / om_tr_s
    fy_tr = -thrust_tr
    mx += -h_tr * thrust_tr
    mz += l_tr * thrust_tr

    # ---- rotor wake geometry (downwash on fuselage and stabiliser) ----------
    v_down = vi - wa  # downward air speed through the disc, body frame
    width = p[P.P_WAKE_SHARPNESS]
    vd_s = v_down if v_down > 0.3 else 0.3
    x_w = -h_mr * ua / vd_s  # aft displacement of the wake at CG depth
    gate = smooth_step(v_down, 0.3)
    l_ht = p[P.P_HT_ARM]
    k_fus = gate * smooth_window(x_w, -R, R, width)
    k_ht = gate * smooth_window(x_w, -l_ht - R, R - l_ht, width)

    # ---- fuselage -------------------------------------------------------------
    hr = 0.5 * rho
    wf = wa - k_fus * vi
    vinf = math.sqrt(ua * ua + va * va + wf * wf)
    fx_f = -hr * p[P.P_FUS_SX] * ua * vinf
    fy_f = -hr * p[P.P_FUS_SY] * va * vinf
    fz_f = -hr * p[P.P_FUS_SZ] * wf * vinf

    # ---- horizontal stabiliser and vertical fin --------------------------------
    tan_s = p[P.P_SURF_TAN_STALL]
    sin_s = p[P.P_SURF_SIN_STALL]
    sc_s = p[P.P_SURF_CN_STALL]
    cn90 = p[P.P_SURF_CN90]
    w_ht = wa + qr * l_ht - k_ht * vi
    fz_ht = surface_force(ua, w_ht, hr * p[P.P_HT_AREA], p[P.P_HT_LIFT_SLOPE],
                          tan_s, sin_s, sc_s, cn90)
    my += l_ht * fz_ht

    l_vf = p[P.P_VF_ARM]
    h_vf = p[P.P_VF_HEIGHT]
    u_vf = ua - qr * h_vf
    v_vf = va + pr * h_vf - rr * l_vf - p[P.P_VF_TR_BLOCKAGE] * vi_tr
    fy_vf = surface_force(u_vf, v_vf, hr * p[P.P_VF_AREA], p[P.P_VF_LIFT_SLOPE],
                          tan_s, sin_s, sc_s, cn90)
    mx += h_vf * fy_vf
    mz += -l_vf * fy_vf

    fx = fx_mr + fx_f
    fy = fy_mr + fy_tr + fy_f + fy_vf
    fz = fz_mr + fz_f + fz_ht
    if p[P.P_AERO_ON] == 0.0:
        fx = 0.0
        fy = 0.0
        fz = 0.0
        mx = 0.0
        my = 0.0
        mz = 0.0

    # ---- rigid body -----------------------------------------------------------
    m = p[P.P_MASS]
    ixx = p[P.P_IXX]
    iyy = p[P.P_IYY]
    izz = p[P.P_IZZ]
    out[0] = vwx
    out[1] = vwy
    out[2] = vwz
    out[3] = 0.5 * (-qx * pr - qy * qr - qz * rr)
    out[4] = 0.5 * (qw * pr + qy * rr - qz * qr)
    out[5] = 0.5 * (qw * qr - qx * rr + qz * pr)
    out[6] = 0.5 * (qw * rr + qx * qr - qy * pr)
    out[7] = (r00 * fx + r01 * fy + r02 * fz) / m
    out[8] = (r10 * fx + r11 * fy + r12 * fz) / m
    out[9] = (r20 * fx + r21 * fy + r22 * fz) / m + p[P.P_GRAVITY]
    dp = (mx - (izz - iyy) * qr * rr) / ixx
    dq = (my - (ixx - izz) * rr * pr) / iyy
    dr = (mz - (iyy - ixx) * pr * qr) / izz
    out[10] = dp
    out[11] = dq
    out[12] = dr
    out[13] = da1
    out[14] = db1
    d_om = (q_eng - q_mr - p[P.P_TR_GEAR] * q_tr) / p[P.P_ROTOR_INERTIA] - dr
    if om <= 0.0 and d_om < 0.0:
        d_om = 0.0  # one-way clutch: the rotor never turns backwards
    out[15] = d_om
    out[16] = ds_lat
    out[17] = ds_lon
    out[18] = ds_tail
    out[19] = ds_coll
    out[20] = d_xi_gyro
    out[21] = d_xi_gov

    if want_diag:
        diag[D_MR_THRUST] = thrust
        diag[D_MR_TORQUE] = q_mr
        diag[D_MR_POWER] = p_mr
        diag[D_TR_THRUST] = thrust_tr
        diag[D_TR_TORQUE] = q_tr
        diag[D_TR_POWER] = p_tr
        diag[D_MR_INFLOW] = vi
        diag[D_TR_INFLOW] = vi_tr
        diag[D_A1] = a1
        diag[D_B1] = b1
        diag[D_OMEGA] = om
        diag[D_ENG_TORQUE] = q_eng
        diag[D_ENG_POWER] = q_eng * om_a
        diag[D_THROTTLE] = thr
        diag[D_COLL_PITCH] = th_coll
        diag[D_LON_PITCH] = th_lon
        diag[D_LAT_PITCH] = th_lat
        diag[D_TR_PITCH] = th_tr
        diag[D_YAW_CMD] = r_cmd
        diag[D_FORCE] = fx
        diag[D_FORCE + 1] = fy
        diag[D_FORCE + 2] = fz
        diag[D_MOMENT] = mx
        diag[D_MOMENT + 1] = my
        diag[D_MOMENT + 2] = mz
        diag[D_MR_FORCE] = fx_mr
        diag[D_MR_FORCE + 1] = fy_mr
        diag[D_MR_FORCE + 2] = fz_mr
        diag[D_TAIL_WAKE] = k_ht
        diag[D_FUS_WAKE] = k_fus


@njit(cache=True, error_model="numpy")
def derivative_into(xf, u, wind_w, p, out):
    """Allocation-free :func:`derivative`: writes dxf/dt into ``out`` (NX,)."""
    _eval(xf, u, wind_w, p, out, out, False)


@njit(cache=True, error_model="numpy")
def derivative(xf, u, wind_w, p):
    """Time derivative of the full world state.

    ``xf`` (NX,) full state (:mod:`aerobat.sim.state`), ``u`` (4,) normalised
    sticks [lat cyclic, lon cyclic, tail yaw-rate command, collective] clipped
    to [-1, 1], ``wind_w`` (3,) air velocity m/s in the world (NED) frame,
    ``p`` (NP,) from :func:`aerobat.sim.params.pack`.  Returns ``dxf`` (NX,)
    in the units of the state per second.
    """
    out = np.empty(NX)
    _eval(xf, u, wind_w, p, out, out, False)
    return out


@njit(cache=True, error_model="numpy")
def _derivative_diag(xf, u, wind_w, p):
    out = np.empty(NX)
    diag = np.empty(ND)
    _eval(xf, u, wind_w, p, out, diag, True)
    return out, diag


class Diagnostics(NamedTuple):
    """Named intermediate quantities of one derivative evaluation (SI units).

    Thrusts are signed: main thrust along the disc normal "up" (−z body for
    the undeflected disc; negative when inverted), tail thrust along −y body.
    ``force_body`` / ``moment_body`` (3,) are the total aerodynamic + rotor
    force (N, without gravity) and moment about the CG (N m) in body axes;
    ``main_rotor_force_body`` (3,) N is the rotor's part (thrust + H-force);
    the ``*_in_wake`` factors in [0, 1] say how much rotor downwash reaches the
    stabiliser and the fuselage; ``dxf`` (NX,) is the state derivative.
    """

    main_thrust: float
    main_torque: float
    main_power: float
    tail_thrust: float
    tail_torque: float
    tail_power: float
    main_inflow: float
    tail_inflow: float
    a1: float
    b1: float
    rotor_speed: float
    engine_torque: float
    engine_power: float
    throttle: float
    collective_pitch: float
    lon_cyclic_pitch: float
    lat_cyclic_pitch: float
    tail_pitch: float
    yaw_rate_command: float
    force_body: np.ndarray
    moment_body: np.ndarray
    main_rotor_force_body: np.ndarray
    stabiliser_in_wake: float
    fuselage_in_wake: float
    dxf: np.ndarray


def diagnostics(xf, u, wind=None, p=None) -> Diagnostics:
    """:class:`Diagnostics` at state ``xf`` (NX,), sticks ``u`` (4,), wind (3,) m/s world.

    ``p`` is a packed parameter vector (default: the X-Cell 60).
    """
    xf = np.ascontiguousarray(xf, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    if xf.shape != (NX,):
        raise ValueError(f"xf: expected shape ({NX},), got {xf.shape}")
    if u.shape != (4,):
        raise ValueError(f"u: expected shape (4,), got {u.shape}")
    wind = np.zeros(3) if wind is None else np.ascontiguousarray(wind, dtype=float)
    if wind.shape != (3,):
        raise ValueError(f"wind: expected shape (3,), got {wind.shape}")
    p = P.pack(P.XCELL60) if p is None else np.ascontiguousarray(p, dtype=float)
    if p.shape != (P.NP,):
        raise ValueError(f"p: expected shape ({P.NP},), got {p.shape}")
    dxf, d = _derivative_diag(xf, u, wind, p)
    return Diagnostics(
        main_thrust=float(d[D_MR_THRUST]), main_torque=float(d[D_MR_TORQUE]),
        main_power=float(d[D_MR_POWER]), tail_thrust=float(d[D_TR_THRUST]),
        tail_torque=float(d[D_TR_TORQUE]), tail_power=float(d[D_TR_POWER]),
        main_inflow=float(d[D_MR_INFLOW]), tail_inflow=float(d[D_TR_INFLOW]),
        a1=float(d[D_A1]), b1=float(d[D_B1]), rotor_speed=float(d[D_OMEGA]),
        engine_torque=float(d[D_ENG_TORQUE]), engine_power=float(d[D_ENG_POWER]),
        throttle=float(d[D_THROTTLE]), collective_pitch=float(d[D_COLL_PITCH]),
        lon_cyclic_pitch=float(d[D_LON_PITCH]), lat_cyclic_pitch=float(d[D_LAT_PITCH]),
        tail_pitch=float(d[D_TR_PITCH]), yaw_rate_command=float(d[D_YAW_CMD]),
        force_body=d[D_FORCE:D_FORCE + 3].copy(), moment_body=d[D_MOMENT:D_MOMENT + 3].copy(),
        main_rotor_force_body=d[D_MR_FORCE:D_MR_FORCE + 3].copy(),
        stabiliser_in_wake=float(d[D_TAIL_WAKE]), fuselage_in_wake=float(d[D_FUS_WAKE]),
        dxf=dxf,
    )
