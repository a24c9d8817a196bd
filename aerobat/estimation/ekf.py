"""Onboard error-state (multiplicative) extended Kalman filter: IMU + magnetometer + camera.

Learning side: this module sees only measurement streams (never ``aerobat.sim``).

Model
-----
Nominal state (16,) ``[p_w (3) m NED, q (4) body->world, v_w (3) m/s NED,
b_g (3) rad/s, b_a (3) m/s²]``; error state (15,) ``[δp, δθ, δv, δb_g, δb_a]``
with ``q = q̂ ⊗ exp(δθ)`` (body-frame rotation vector, as in
:mod:`aerobat.geometry`).

IMU propagation from sample i-1 to i (``dt = t_i - t_{i-1}``; trapezoidal
averages of the two samples; ``Exp`` the rotation matrix of a rotation vector)::

    ω̂ = ½(g_{i-1} + g_i) - b_g,   f̂ = ½(a_{i-1} + a_i) - b_a
    q' = q ⊗ exp(ω̂ dt)                       (attitude)
    a  = R(q) Exp(ω̂ dt/2) f̂ + [0, 0, g]      (specific force at mid-step)
    v' = v + a dt,   p' = p + v dt + ½ a dt²,   biases constant.

The transition matrix ``F = ∂(x' ⊟ x̂')/∂δx`` is the *exact* Jacobian of this
discrete step (checked against finite differences in the tests): with
``Γ = Exp(ω̂ dt)``, ``Γ½ = Exp(ω̂ dt/2)``, ``J``/``J½`` the right Jacobians of
SO(3) at ``ω̂ dt``/``ω̂ dt/2``, ``u = Γ½ f̂`` and ``R½ = R Γ½``::

    δθ' = Γᵀ δθ - J dt δb_g
    δv' = δv - dt R [u]× δθ + ½dt² R½ [f̂]× J½ δb_g - dt R½ δb_a
    δp' = δp + dt δv - ½dt² R [u]× δθ + ¼dt³ R½ [f̂]× J½ δb_g - ½dt² R½ δb_a

Process noise per step: gyro white noise (per-sample variance
``σ_g²/dt`` from the density) through ``-J dt``; accelerometer noise through
``-R½ dt`` (and ``-½ R½ dt²`` on position); bias random walks ``walk² dt``.
Unmodelled scale errors are covered by an extra white variance
``(scale_std · |reading|)² · max(1, scale_corr_s · imu_rate_hz)``: a per-flight constant
scale error integrates coherently over a manoeuvre, so its white stand-in carries the
variance of ``scale_corr_s`` (0.3 s) of samples rather than of one (measured on the
pilot's flips: with one sample the filter was overconfident about attitude and the
smoother worse than the filter; docs/estimation.md); a saturated axis (|reading| >= 0.999 range)
gets ``saturation_std²`` (the reading is clipped, the truth unknown).

Updates
-------
* magnetometer (every IMU sample): ``z = R(q)ᵀ m_w + n``, ``H_θ = [R̂ᵀ m_w]×``;
* camera fix of the position captured at ``c`` and delivered at ``c + latency``:
  ``z = p(c) + n``, applied at the IMU sample ``k`` with ``t_k <= c < t_{k+1}``
  as ``h = p̂_k + v̂_k (c - t_k)`` (``H = [I, 0, (c - t_k) I, 0, 0]``); a fix
  with variance >= ``camera_skip_var_m2`` (the camera system's "no fix", 1000
  m²) is skipped.

Vector measurements are processed as sequential scalar updates (diagonal
noise) about one linearisation point, followed by the multiplicative reset
``q ← q ⊗ exp(δθ)``, ``P ← G P Gᵀ`` with ``G_θθ = I - ½[δθ]×``.

Delayed camera fixes: history buffer and re-propagation
-------------------------------------------------------
The filter keeps a buffer of its recent samples (IMU readings, prior/posterior
nominal states and covariances, transition matrices, the camera fix applied
at each sample).  When a fix arrives it is applied at its capture sample and
the filter re-propagates (re-applying magnetometer and earlier camera updates)
up to the present.  Chosen over Larsen's method or stochastic cloning because
it is *exact* -- the stored history is identical to that of a filter that
received every fix without delay, re-linearised on the corrected states (the
other two methods linearise around the uncorrected trajectory and, with a
30 Hz camera and 50 ms latency, would need two overlapping clones) -- and
because that exact history is what the RTS smoother needs.  The price, ~17
re-propagated samples per fix at 333 Hz, is affordable in compiled code
(see ``benchmarks/estimation.py``).

The onboard estimate at a sample is the posterior *as known then* (fixes
delivered later do not change it); the history (for the smoother) holds the
final, delay-corrected values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["EkfConfig", "Measurements", "FilterHistory", "FilterResult", "OnlineFilter",
           "run_filter", "initial_covariance", "nominal_from_x13", "x13_from_nominal",
           "NOMINAL_DIM", "ERROR_DIM", "propagate_nominal", "transition_matrix",
           "mag_jacobian", "camera_jacobian", "propagate_step", "extrapolated_estimates",
           "MAX_EXTRAPOLATION_S"]

NOMINAL_DIM = 16
ERROR_DIM = 15

# indices of the packed configuration vector
C_GYRO_ND = 0
C_ACCEL_ND = 1
C_GYRO_WALK = 2
C_ACCEL_WALK = 3
C_GYRO_SCALE = 4
C_ACCEL_SCALE = 5
C_GYRO_RANGE = 6
C_ACCEL_RANGE = 7
C_SAT_GYRO = 8
C_SAT_ACCEL = 9
C_MAG = 10  # 10..12
C_MAG_STD = 13
C_CAM_SKIP = 14
C_GRAVITY = 15
C_USE_MAG = 16
C_IMU_RATE = 17
NC = 18

# 3x3 blocks of the transition matrix (rows/cols: δp, δθ, δv, δb_g, δb_a):
# 0 zero, 1 dense, 2 diagonal (I or dt I)
_NZB = np.array([[2, 1, 2, 1, 1],
                 [0, 1, 0, 1, 0],
                 [0, 1, 2, 1, 1],
                 [0, 0, 0, 2, 0],
                 [0, 0, 0, 0, 2]], dtype=np.int64)


@dataclass(frozen=True)
class EkfConfig:
    """What the filter assumes about the sensors (SI units; body axes; NED).

    These are datasheet-level values that a real integrator would know; they
    mirror the defaults of the world's sensor suite.  ``*_noise_density``
    white noise (rad/s/√Hz, m/s²/√Hz), ``*_bias_walk`` (rad/s/√s, m/s²/√s),
    ``*_scale_std`` unmodelled scale error covered as extra noise (-), with
    ``scale_corr_s`` the time (s) over which it is taken to act coherently (module doc),
    ``gyro_range_radps`` / ``accel_range_mps2`` saturation ranges (a reading at
    0.999 of the range is flagged saturated and gets ``saturation_std_*`` noise),
    ``mag_ned`` unit Earth-field direction (NED), ``mag_noise_std`` (-),
    ``use_mag`` magnetometer updates on/off, ``camera_skip_var_m2`` fixes
    reporting this variance or more are skipped (m²), ``max_delay_s`` the
    oldest capture age a fix may have (sets the re-propagation buffer, s),
    ``gravity`` m/s², ``imu_rate_hz`` nominal IMU rate (Hz; sizes the buffer and
    gives the per-sample gyro noise of the output angular rate).  Initial
    uncertainty (1σ): ``init_pos_std`` m, ``init_att_std`` rad, ``init_vel_std``
    m/s, ``init_gyro_bias_std`` rad/s, ``init_accel_bias_std`` m/s².
    """

    gyro_noise_density: float = 7e-4
    accel_noise_density: float = 5e-3
    gyro_bias_walk: float = 2e-4
    accel_bias_walk: float = 1e-3
    gyro_scale_std: float = 0.002
    accel_scale_std: float = 0.002
    scale_corr_s: float = 0.3
    gyro_range_radps: float = math.radians(1200.0)
    accel_range_mps2: float = 10.0 * 9.81
    saturation_std_gyro: float = 3.0
    saturation_std_accel: float = 10.0
    mag_ned: tuple[float, float, float] = (0.5, 0.0, 0.8660254037844386)
    mag_noise_std: float = 0.01
    use_mag: bool = True
    camera_skip_var_m2: float = 100.0
    max_delay_s: float = 0.25
    gravity: float = 9.81
    imu_rate_hz: float = 333.0
    init_pos_std: float = 0.05
    init_att_std: float = 0.03
    init_vel_std: float = 0.05
    init_gyro_bias_std: float = 0.02
    init_accel_bias_std: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("mag_ned", "use_mag"):
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"EkfConfig.{f.name}: must be a finite number >= 0, got {v!r}")
        for name in ("gyro_range_radps", "accel_range_mps2", "camera_skip_var_m2",
                     "max_delay_s", "gravity", "imu_rate_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"EkfConfig.{name}: must be > 0")
        m = np.asarray(self.mag_ned, dtype=float)
        if m.shape != (3,) or abs(np.linalg.norm(m) - 1.0) > 1e-6:
            raise ValueError("EkfConfig.mag_ned: expected a unit 3-vector (NED)")

    def pack(self) -> np.ndarray:
        """Float64 vector (NC,) for the kernels."""
        c = np.empty(NC)
        c[C_GYRO_ND] = self.gyro_noise_density
        c[C_ACCEL_ND] = self.accel_noise_density
        c[C_GYRO_WALK] = self.gyro_bias_walk
        c[C_ACCEL_WALK] = self.accel_bias_walk
        k = math.sqrt(max(1.0, self.scale_corr_s * self.imu_rate_hz))
        c[C_GYRO_SCALE] = self.gyro_scale_std * k
        c[C_ACCEL_SCALE] = self.accel_scale_std * k
        c[C_GYRO_RANGE] = self.gyro_range_radps
        c[C_ACCEL_RANGE] = self.accel_range_mps2
        c[C_SAT_GYRO] = self.saturation_std_gyro
        c[C_SAT_ACCEL] = self.saturation_std_accel
        c[C_MAG:C_MAG + 3] = self.mag_ned
        c[C_MAG_STD] = self.mag_noise_std
        c[C_CAM_SKIP] = self.camera_skip_var_m2
        c[C_GRAVITY] = self.gravity
        c[C_USE_MAG] = 1.0 if self.use_mag else 0.0
        c[C_IMU_RATE] = self.imu_rate_hz
        return c


class Measurements(NamedTuple):
    """Sensor streams the filter consumes (time-first, SI units).

    ``imu_t`` (N,) s strictly increasing; ``gyro`` (N, 3) rad/s body;
    ``accel`` (N, 3) m/s² specific force body; ``mag`` (N, 3) unit field body;
    ``vision_t`` (M,) s delivery time (non-decreasing); ``vision_t_capture``
    (M,) s; ``vision_p`` (M, 3) m NED; ``vision_var`` (M,) m² per axis.
    """

    imu_t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    vision_t: np.ndarray
    vision_t_capture: np.ndarray
    vision_p: np.ndarray
    vision_var: np.ndarray

    @staticmethod
    def from_extras(extras) -> Measurements:
        """From FlightLog-style extras (``imu.t``, ``imu.gyro_radps``, ``imu.accel_mps2``,
        ``imu.mag_unit``, ``vision.t``, ``vision.t_capture_s``, ``vision.p_m``,
        ``vision.var_m2``)."""
        keys = ("imu.t", "imu.gyro_radps", "imu.accel_mps2", "imu.mag_unit", "vision.t",
                "vision.t_capture_s", "vision.p_m", "vision.var_m2")
        for k in keys:
            if k not in extras:
                raise ValueError(f"extras: missing stream {k!r}")
        return Measurements(*[np.asarray(extras[k], dtype=float) for k in keys]).validated()

    @staticmethod
    def from_fields(obj) -> Measurements:
        """From any object with attributes named like the fields (e.g. the world's
        ``SensorData``), validated."""
        try:
            return Measurements(*[getattr(obj, f) for f in Measurements._fields]).validated()
        except AttributeError as e:
            raise ValueError(f"obj: missing a measurement stream ({e})") from None

    def validated(self) -> Measurements:
        """Self with float64 contiguous arrays; raises ValueError on bad shapes."""
        a = [np.ascontiguousarray(v, dtype=np.float64) for v in self]
        m = Measurements(*a)
        n = m.imu_t.shape[0]
        if m.imu_t.ndim != 1:
            raise ValueError(f"imu_t: expected shape (N,), got {m.imu_t.shape}")
        for name in ("gyro", "accel", "mag"):
            if getattr(m, name).shape != (n, 3):
                raise ValueError(f"{name}: expected shape ({n}, 3), got {getattr(m, name).shape}")
        k = m.vision_t.shape[0]
        if m.vision_t.shape != (k,) or m.vision_t_capture.shape != (k,):
            raise ValueError("vision_t: vision_t and vision_t_capture must have shape (M,)")
        if m.vision_p.shape != (k, 3) or m.vision_var.shape != (k,):
            raise ValueError(f"vision_p: expected shapes ({k}, 3) and var ({k},)")
        code = _validate_kernel(*m)
        if code:
            raise ValueError(_VALIDATION_ERRORS[code])
        return m

    def slice_time(self, t0: float, t1: float) -> Measurements:
        """IMU samples with ``t0 <= imu_t < t1`` and fixes delivered in ``[t0, t1)``."""
        i = (self.imu_t >= t0) & (self.imu_t < t1)
        j = (self.vision_t >= t0) & (self.vision_t < t1)
        return Measurements(self.imu_t[i], self.gyro[i], self.accel[i], self.mag[i],
                            self.vision_t[j], self.vision_t_capture[j], self.vision_p[j],
                            self.vision_var[j])


_VALIDATION_ERRORS = {
    1: "imu_t: must be strictly increasing",
    2: "vision_t: delivery times must be non-decreasing",
    3: "imu_t: IMU streams contain non-finite values",
    4: "vision_p: camera streams contain non-finite values",
}


@njit(cache=True)
def _validate_kernel(imu_t, gyro, accel, mag, vt, vc, vp, vv):
    """0 if valid, else a key of _VALIDATION_ERRORS (one compiled pass)."""
    for i in range(imu_t.shape[0]):
        if not math.isfinite(imu_t[i]):
            return 3
        if i > 0 and not imu_t[i] > imu_t[i - 1]:
            return 1
        for a in range(3):
            if not (math.isfinite(gyro[i, a]) and math.isfinite(accel[i, a])
                    and math.isfinite(mag[i, a])):
                return 3
    for j in range(vt.shape[0]):
        if not (math.isfinite(vt[j]) and math.isfinite(vc[j]) and math.isfinite(vv[j])):
            return 4
        for a in range(3):
            if not math.isfinite(vp[j, a]):
                return 4
        if j > 0 and vt[j] < vt[j - 1]:
            return 2
    return 0


class FilterHistory(NamedTuple):
    """Final (delay-corrected) filter history at every IMU sample, for smoothing.

    ``t`` (N,) s; ``x_prior``/``x_post`` (N, 16) nominal states before/after the
    updates at the sample; ``P_prior``/``P_post`` (N, 15, 15) error covariances;
    ``F`` (N, 15, 15) transition from sample i-1 to i (``F[0] = I``);
    ``gyro`` (N, 3) rad/s raw gyro (for the 13-state's angular rate).
    """

    t: np.ndarray
    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    F: np.ndarray
    gyro: np.ndarray


class FilterResult(NamedTuple):
    """Onboard filter output at every IMU sample (what was known at that time).

    ``t`` (N,) s; ``x`` (N, 16) nominal states; ``P`` (N, 15, 15) error
    covariances; ``x13`` (N, 13) 13-states ``[p, q, v, ω_b = gyro - b̂_g]``;
    ``P12`` (N, 12, 12) covariance of the 13-state's error ``[δp, δθ, δv, δω]``;
    ``history`` the :class:`FilterHistory` (None unless kept);
    ``n_fixes_used``, ``n_fixes_skipped`` (no-fix variance), ``n_fixes_too_old``.
    """

    t: np.ndarray
    x: np.ndarray
    P: np.ndarray
    x13: np.ndarray
    P12: np.ndarray
    history: FilterHistory | None
    n_fixes_used: int
    n_fixes_skipped: int
    n_fixes_too_old: int


# ---------------------------------------------------------------------------------------
# small compiled helpers (scalar code on preallocated arrays)
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _rotmat(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def _so3_exp_jr(ph0, ph1, ph2, E, J):
    """Rotation matrix E = Exp(φ) and right Jacobian J = J_r(φ) (3, 3)."""
    th2 = ph0 * ph0 + ph1 * ph1 + ph2 * ph2
    th = math.sqrt(th2)
    if th < 1e-6:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
        c = 1.0 / 6.0 - th2 / 120.0
        bj = 0.5 - th2 / 24.0
        cj = 1.0 / 6.0 - th2 / 120.0
    else:
        s = math.sin(th)
        co = math.cos(th)
        a = s / th
        b = (1.0 - co) / th2
        c = (th - s) / (th2 * th)
        bj = b
        cj = c
    # K = [φ]×, K² = φφᵀ - th² I
    K = ((0.0, -ph2, ph1), (ph2, 0.0, -ph0), (-ph1, ph0, 0.0))
    ph = (ph0, ph1, ph2)
    for i in range(3):
        for j in range(3):
            k2 = ph[i] * ph[j] - (th2 if i == j else 0.0)
            d = 1.0 if i == j else 0.0
            E[i, j] = d + a * K[i][j] + b * k2
            J[i, j] = d - bj * K[i][j] + cj * k2
    _ = c


@njit(cache=True)
def _quat_mul_exp4(w, x, y, z, ph0, ph1, ph2, out):
    """out = normalise([w, x, y, z] ⊗ exp(φ))."""
    th = math.sqrt(ph0 * ph0 + ph1 * ph1 + ph2 * ph2)
    if th < 1e-8:
        ew = 1.0 - th * th / 8.0
        s = 0.5 - th * th / 48.0
    else:
        ew = math.cos(0.5 * th)
        s = math.sin(0.5 * th) / th
    ex, ey, ez = s * ph0, s * ph1, s * ph2
    o0 = w * ew - x * ex - y * ey - z * ez
    o1 = w * ex + x * ew + y * ez - z * ey
    o2 = w * ey - x * ez + y * ew + z * ex
    o3 = w * ez + x * ey - y * ex + z * ew
    n = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2 + o3 * o3)
    out[0] = o0 / n
    out[1] = o1 / n
    out[2] = o2 / n
    out[3] = o3 / n


@njit(cache=True)
def _propagate(x, P, g0, a0, g1, a1, dt, cfg, xo, Po, F, A, Q, sat, W3, W1, NZ):
    """One IMU step: nominal x (16) -> xo, covariance P -> Po = F P Fᵀ + Q.

    ``g0, a0`` / ``g1, a1`` (3,) the readings at the start/end of the step,
    ``dt`` s.  Writes F (15, 15); A, Q (15, 15) are scratch.  Returns the
    number of saturated axes (flags in ``sat`` (6,)).  W3 (10, 3, 3), W1 (6, 3)
    float and NZ (15, 16) int64 are preallocated workspaces."""
    wb0 = 0.5 * (g0[0] + g1[0]) - x[10]
    wb1 = 0.5 * (g0[1] + g1[1]) - x[11]
    wb2 = 0.5 * (g0[2] + g1[2]) - x[12]
    fb0 = 0.5 * (a0[0] + a1[0]) - x[13]
    fb1 = 0.5 * (a0[1] + a1[1]) - x[14]
    fb2 = 0.5 * (a0[2] + a1[2]) - x[15]
    R = W3[0]
    G = W3[1]
    J = W3[2]
    Gh = W3[3]
    Jh = W3[4]
    _rotmat(x[3:7], R)
    _so3_exp_jr(wb0 * dt, wb1 * dt, wb2 * dt, G, J)
    _so3_exp_jr(0.5 * wb0 * dt, 0.5 * wb1 * dt, 0.5 * wb2 * dt, Gh, Jh)
    fb = (fb0, fb1, fb2)
    u = W1[0]
    for i in range(3):
        u[i] = Gh[i, 0] * fb0 + Gh[i, 1] * fb1 + Gh[i, 2] * fb2
    Rm = W3[5]
    for i in range(3):
        for j in range(3):
            Rm[i, j] = R[i, 0] * Gh[0, j] + R[i, 1] * Gh[1, j] + R[i, 2] * Gh[2, j]
    acc = W1[1]
    for i in range(3):
        acc[i] = R[i, 0] * u[0] + R[i, 1] * u[1] + R[i, 2] * u[2]
    acc[2] += cfg[C_GRAVITY]
    for i in range(3):
        xo[i] = x[i] + x[7 + i] * dt + 0.5 * acc[i] * dt * dt
        xo[7 + i] = x[7 + i] + acc[i] * dt
        xo[10 + i] = x[10 + i]
        xo[13 + i] = x[13 + i]
    _quat_mul_exp4(x[3], x[4], x[5], x[6], wb0 * dt, wb1 * dt, wb2 * dt, xo[3:7])
    # ---- transition matrix ----
    for i in range(15):
        for j in range(15):
            F[i, j] = 0.0
        F[i, i] = 1.0
    # R [u]x
    Ru = W3[6]
    Mf = W3[7]  # Rm [fb]x Jh
    ux = ((0.0, -u[2], u[1]), (u[2], 0.0, -u[0]), (-u[1], u[0], 0.0))
    fx = ((0.0, -fb[2], fb[1]), (fb[2], 0.0, -fb[0]), (-fb[1], fb[0], 0.0))
    T1 = W3[8]
    for i in range(3):
        for j in range(3):
            Ru[i, j] = R[i, 0] * ux[0][j] + R[i, 1] * ux[1][j] + R[i, 2] * ux[2][j]
            T1[i, j] = Rm[i, 0] * fx[0][j] + Rm[i, 1] * fx[1][j] + Rm[i, 2] * fx[2][j]
    for i in range(3):
        for j in range(3):
            Mf[i, j] = T1[i, 0] * Jh[0, j] + T1[i, 1] * Jh[1, j] + T1[i, 2] * Jh[2, j]
    h2 = 0.5 * dt * dt
    h3 = 0.25 * dt * dt * dt
    for i in range(3):
        F[i, 6 + i] = dt
        for j in range(3):
            F[i, 3 + j] = -h2 * Ru[i, j]
            F[i, 9 + j] = h3 * Mf[i, j]
            F[i, 12 + j] = -h2 * Rm[i, j]
            F[3 + i, 3 + j] = G[j, i]
            F[3 + i, 9 + j] = -dt * J[i, j]
            F[6 + i, 3 + j] = -dt * Ru[i, j]
            F[6 + i, 9 + j] = h2 * Mf[i, j]
            F[6 + i, 12 + j] = -dt * Rm[i, j]
    # ---- process noise ----
    ns = 0
    vg = W1[2]
    va = W1[3]
    gr = cfg[C_GYRO_RANGE] * 0.999
    ar = cfg[C_ACCEL_RANGE] * 0.999
    wb = (wb0, wb1, wb2)
    for a in range(3):
        vg[a] = cfg[C_GYRO_ND] ** 2 / dt + (cfg[C_GYRO_SCALE] * wb[a]) ** 2
        va[a] = cfg[C_ACCEL_ND] ** 2 / dt + (cfg[C_ACCEL_SCALE] * fb[a]) ** 2
        sat[a] = 0.0
        sat[3 + a] = 0.0
        if abs(g0[a]) >= gr or abs(g1[a]) >= gr:
            vg[a] += cfg[C_SAT_GYRO] ** 2
            sat[a] = 1.0
            ns += 1
        if abs(a0[a]) >= ar or abs(a1[a]) >= ar:
            va[a] += cfg[C_SAT_ACCEL] ** 2
            sat[3 + a] = 1.0
            ns += 1
    for i in range(15):
        for j in range(15):
            Q[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            sg = 0.0
            sa = 0.0
            for k in range(3):
                sg += J[i, k] * vg[k] * J[j, k]
                sa += Rm[i, k] * va[k] * Rm[j, k]
            Q[3 + i, 3 + j] = dt * dt * sg
            Q[6 + i, 6 + j] = dt * dt * sa
            Q[i, 6 + j] = 0.5 * dt * dt * dt * sa
            Q[6 + i, j] = 0.5 * dt * dt * dt * sa
            Q[i, j] = 0.25 * dt * dt * dt * dt * sa
        Q[9 + i, 9 + i] = cfg[C_GYRO_WALK] ** 2 * dt
        Q[12 + i, 12 + i] = cfg[C_ACCEL_WALK] ** 2 * dt
    # ---- Po = F P Fᵀ + Q using the fixed 3x3-block sparsity of F (_NZB) ----
    for i in range(15):
        for j in range(15):
            A[i, j] = 0.0
    for rb in range(5):
        for cb in range(5):
            code = _NZB[rb, cb]
            r0 = 3 * rb
            c0 = 3 * cb
            if code == 1:
                for i in range(3):
                    f0 = F[r0 + i, c0]
                    f1 = F[r0 + i, c0 + 1]
                    f2 = F[r0 + i, c0 + 2]
                    for j in range(15):
                        A[r0 + i, j] += f0 * P[c0, j] + f1 * P[c0 + 1, j] + f2 * P[c0 + 2, j]
            elif code == 2:
                for i in range(3):
                    f = F[r0 + i, c0 + i]
                    for j in range(15):
                        A[r0 + i, j] += f * P[c0 + i, j]
    for i in range(15):
        for j in range(15):
            Po[i, j] = Q[i, j]
    for rb in range(5):
        for cb in range(5):
            code = _NZB[rb, cb]
            r0 = 3 * rb
            c0 = 3 * cb
            if code == 1:
                for j in range(3):
                    f0 = F[r0 + j, c0]
                    f1 = F[r0 + j, c0 + 1]
                    f2 = F[r0 + j, c0 + 2]
                    for i in range(r0 + j + 1):
                        Po[i, r0 + j] += A[i, c0] * f0 + A[i, c0 + 1] * f1 + A[i, c0 + 2] * f2
            elif code == 2:
                for j in range(3):
                    f = F[r0 + j, c0 + j]
                    for i in range(r0 + j + 1):
                        Po[i, r0 + j] += A[i, c0 + j] * f
    for i in range(15):
        for j in range(i + 1, 15):
            Po[j, i] = Po[i, j]
    return ns


@njit(cache=True)
def _scalar_update(P, dx, hidx, hval, nh, resid, r, Ph):
    """Sequential scalar update with ``H`` having ``nh`` nonzeros (``hidx``, ``hval``).

    ``resid`` = z - h(x̂) (linearisation point fixed); ``dx`` (15,) the
    accumulated correction is updated in place, as is ``P``.  Ph (15,) scratch."""
    for i in range(15):
        s = 0.0
        for k in range(nh):
            s += P[i, hidx[k]] * hval[k]
        Ph[i] = s
    S = r
    nu = resid
    for k in range(nh):
        S += hval[k] * Ph[hidx[k]]
        nu -= hval[k] * dx[hidx[k]]
    if not (S > 0.0):
        return
    for i in range(15):
        dx[i] += Ph[i] * nu / S
    for i in range(15):
        ki = Ph[i] / S
        for j in range(i, 15):
            v = P[i, j] - ki * Ph[j]
            P[i, j] = v
            P[j, i] = v


@njit(cache=True)
def _reset(x, P, dx):
    """Inject the correction dx (15,) into nominal x (16,) and reset P."""
    for i in range(3):
        x[i] += dx[i]
        x[7 + i] += dx[6 + i]
        x[10 + i] += dx[9 + i]
        x[13 + i] += dx[12 + i]
    _quat_mul_exp4(x[3], x[4], x[5], x[6], dx[3], dx[4], dx[5], x[3:7])
    # G = I - 1/2 [dθ]x on the attitude block: P <- G P Gᵀ
    t0, t1, t2 = 0.5 * dx[3], 0.5 * dx[4], 0.5 * dx[5]
    if t0 == 0.0 and t1 == 0.0 and t2 == 0.0:
        return
    Gm = ((1.0, t2, -t1), (-t2, 1.0, t0), (t1, -t0, 1.0))
    for j in range(15):
        p3, p4, p5 = P[3, j], P[4, j], P[5, j]
        for i in range(3):
            P[3 + i, j] = Gm[i][0] * p3 + Gm[i][1] * p4 + Gm[i][2] * p5
    for i in range(15):
        c0 = P[i, 3]
        c1 = P[i, 4]
        c2 = P[i, 5]
        for j in range(3):
            P[i, 3 + j] = c0 * Gm[j][0] + c1 * Gm[j][1] + c2 * Gm[j][2]
    # exact symmetry (the two passes round differently)
    for i in range(3, 6):
        for j in range(15):
            if j != i:
                v = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = v
                P[j, i] = v


@njit(cache=True)
def _mag_update(x, P, m, cfg, dx, Ph, W3, W1, hidx, hval):
    """Magnetometer update of (x, P) in place with reading m (3,) body."""
    R = W3[9]
    _rotmat(x[3:7], R)
    mw0, mw1, mw2 = cfg[C_MAG], cfg[C_MAG + 1], cfg[C_MAG + 2]
    h0 = R[0, 0] * mw0 + R[1, 0] * mw1 + R[2, 0] * mw2
    h1 = R[0, 1] * mw0 + R[1, 1] * mw1 + R[2, 1] * mw2
    h2 = R[0, 2] * mw0 + R[1, 2] * mw1 + R[2, 2] * mw2
    r = cfg[C_MAG_STD] ** 2
    if r <= 0.0:
        r = 1e-12
    for i in range(15):
        dx[i] = 0.0
    hidx[0] = 3
    hidx[1] = 4
    hidx[2] = 5
    # H = [h]x : row0 (0, -h2, h1), row1 (h2, 0, -h0), row2 (-h1, h0, 0)
    hval[0] = 0.0
    hval[1] = -h2
    hval[2] = h1
    _scalar_update(P, dx, hidx, hval, 3, m[0] - h0, r, Ph)
    hval[0] = h2
    hval[1] = 0.0
    hval[2] = -h0
    _scalar_update(P, dx, hidx, hval, 3, m[1] - h1, r, Ph)
    hval[0] = -h1
    hval[1] = h0
    hval[2] = 0.0
    _scalar_update(P, dx, hidx, hval, 3, m[2] - h2, r, Ph)
    _reset(x, P, dx)


@njit(cache=True)
def _cam_update(x, P, z, var, tau, dx, Ph, hidx, hval):
    """Camera position update: h = p + v tau, per-axis variance var (m²)."""
    for i in range(15):
        dx[i] = 0.0
    r = var if var > 0.0 else 1e-12
    for a in range(3):
        hidx[0] = a
        hidx[1] = 6 + a
        hval[0] = 1.0
        hval[1] = tau
        _scalar_update(P, dx, hidx, hval, 2, z[a] - (x[a] + x[7 + a] * tau), r, Ph)
    _reset(x, P, dx)


# ---------------------------------------------------------------------------------------
# the segment kernel (history ring buffer + delayed fixes by re-propagation)
# ---------------------------------------------------------------------------------------
# counters: 0 samples processed, 1 fixes used, 2 skipped, 3 too old
@njit(cache=True)
def _step_sample(n, cap, ht, himu, hxpr, hPpr, hxpo, hPpo, hF, hcam, cfg, A, Q, sat, dx, Ph,
                 W3, W1, NZ, hidx, hval):
    """(Re)compute slot of sample n from slot n-1: propagate, magnetometer, stored fix."""
    s = n % cap
    sp = (n - 1) % cap
    dt = ht[s] - ht[sp]
    _propagate(hxpo[sp], hPpo[sp], himu[sp, 0:3], himu[sp, 3:6], himu[s, 0:3], himu[s, 3:6],
               dt, cfg, hxpr[s], hPpr[s], hF[s], A, Q, sat, W3, W1, NZ)
    hxpo[s, :] = hxpr[s]
    hPpo[s, :, :] = hPpr[s]
    if cfg[C_USE_MAG] > 0.0:
        _mag_update(hxpo[s], hPpo[s], himu[s, 6:9], cfg, dx, Ph, W3, W1, hidx, hval)
    if hcam[s, 0] > 0.0:
        _cam_update(hxpo[s], hPpo[s], hcam[s, 1:4], hcam[s, 4], hcam[s, 5], dx, Ph, hidx, hval)


@njit(cache=True)
def _filter_segment(imu_t, gyro, accel, mag, fix_t, fix_c, fix_p, fix_var,
                    x0, P0, cfg, ht, himu, hxpr, hPpr, hxpo, hPpo, hF, hcam, ctr,
                    out_x, out_P):
    """Process new IMU samples (m) and fixes; returns the number of fixes consumed.

    History arrays have capacity ``cap = ht.shape[0]`` (ring, slot = n % cap).
    ``ctr`` (4,) int64 counters (persisted).  Writes the onboard posterior of
    each new sample into ``out_x`` (m, 16), ``out_P`` (m, 15, 15)."""
    cap = ht.shape[0]
    A = np.empty((15, 15))
    Q = np.empty((15, 15))
    sat = np.empty(6)
    dx = np.empty(15)
    Ph = np.empty(15)
    W3 = np.empty((10, 3, 3))
    W1 = np.empty((6, 3))
    NZ = np.empty((15, 16), dtype=np.int64)
    hidx = np.empty(3, dtype=np.int64)
    hval = np.empty(3)
    jf = 0
    nfix = fix_t.shape[0]
    m = imu_t.shape[0]
    for i in range(m):
        n = ctr[0]
        s = n % cap
        ht[s] = imu_t[i]
        for a in range(3):
            himu[s, a] = gyro[i, a]
            himu[s, 3 + a] = accel[i, a]
            himu[s, 6 + a] = mag[i, a]
        for a in range(6):
            hcam[s, a] = 0.0
        if n == 0:
            hxpr[s, :] = x0
            hPpr[s, :, :] = P0
            for a in range(15):
                for b in range(15):
                    hF[s, a, b] = 1.0 if a == b else 0.0
            hxpo[s, :] = x0
            hPpo[s, :, :] = P0
            if cfg[C_USE_MAG] > 0.0:
                _mag_update(hxpo[s], hPpo[s], himu[s, 6:9], cfg, dx, Ph, W3, W1, hidx, hval)
        else:
            _step_sample(n, cap, ht, himu, hxpr, hPpr, hxpo, hPpo, hF, hcam, cfg, A, Q, sat,
                         dx, Ph, W3, W1, NZ, hidx, hval)
        ctr[0] = n + 1
        # delayed fixes delivered by now
        while jf < nfix and fix_t[jf] <= imu_t[i]:
            c = fix_c[jf]
            var = fix_var[jf]
            jf += 1
            if var >= cfg[C_CAM_SKIP]:
                ctr[2] += 1
                continue
            # capture slot: largest k <= n with t_k <= c, within the buffer
            oldest = n - cap + 1
            if oldest < 0:
                oldest = 0
            k = n
            while k >= oldest and ht[k % cap] > c:
                k -= 1
            if k < oldest or (k == 0 and ht[0] > c):
                ctr[3] += 1
                continue
            sk = k % cap
            tau = c - ht[sk]
            if hcam[sk, 0] == 0.0:
                hcam[sk, 0] = 1.0
                hcam[sk, 1] = fix_p[jf - 1, 0]
                hcam[sk, 2] = fix_p[jf - 1, 1]
                hcam[sk, 3] = fix_p[jf - 1, 2]
                hcam[sk, 4] = var
                hcam[sk, 5] = tau
            _cam_update(hxpo[sk], hPpo[sk], fix_p[jf - 1], var, tau, dx, Ph, hidx, hval)
            ctr[1] += 1
            for kk in range(k + 1, n + 1):
                _step_sample(kk, cap, ht, himu, hxpr, hPpr, hxpo, hPpo, hF, hcam, cfg, A, Q,
                             sat, dx, Ph, W3, W1, NZ, hidx, hval)
        out_x[i, :] = hxpo[s]
        out_P[i, :, :] = hPpo[s]
    return jf


@njit(cache=True)
def _to_x13(x16, P15, gyro, cfg, x13, P12):
    """13-state (T, 13) and its error covariance (T, 12, 12) from nominal states."""
    T = x16.shape[0]
    vg = cfg[C_GYRO_ND] ** 2 * cfg[C_IMU_RATE]  # per-sample gyro white-noise variance
    for t in range(T):
        for a in range(10):
            x13[t, a] = x16[t, a]
        for a in range(3):
            x13[t, 10 + a] = gyro[t, a] - x16[t, 10 + a]
        for i in range(12):
            for j in range(12):
                P12[t, i, j] = 0.0
        for i in range(9):
            for j in range(9):
                P12[t, i, j] = P15[t, i, j]
        # δω = -δb_g - n_g
        for i in range(9):
            for j in range(3):
                v = -P15[t, i, 9 + j]
                P12[t, i, 9 + j] = v
                P12[t, 9 + j, i] = v
        for i in range(3):
            for j in range(3):
                P12[t, 9 + i, 9 + j] = P15[t, 9 + i, 9 + j]
            P12[t, 9 + i, 9 + i] += vg


def nominal_from_x13(x13: np.ndarray, gyro_bias=(0.0, 0.0, 0.0),
                     accel_bias=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Nominal filter state (16,) from a 13-state (13,) and bias guesses (rad/s, m/s²)."""
    x13 = np.asarray(x13, dtype=float)
    if x13.shape != (13,) or not np.all(np.isfinite(x13)):
        raise ValueError(f"x13: expected a finite (13,) state, got shape {x13.shape}")
    x = np.empty(NOMINAL_DIM)
    x[:10] = x13[:10]
    x[3:7] /= np.linalg.norm(x[3:7])
    x[10:13] = gyro_bias
    x[13:16] = accel_bias
    return x


def x13_from_nominal(x16: np.ndarray, gyro: np.ndarray) -> np.ndarray:
    """13-states (T, 13) from nominal states (T, 16) and raw gyro readings (T, 3) rad/s."""
    x16 = np.asarray(x16, dtype=float)
    out = np.empty((x16.shape[0], 13))
    out[:, :10] = x16[:, :10]
    out[:, 10:] = np.asarray(gyro) - x16[:, 10:13]
    return out


def initial_covariance(config: EkfConfig) -> np.ndarray:
    """Diagonal initial error covariance (15, 15) from the config's ``init_*_std``."""
    s = np.repeat([config.init_pos_std, config.init_att_std, config.init_vel_std,
                   config.init_gyro_bias_std, config.init_accel_bias_std], 3)
    return np.diag(s ** 2)


def _check_init(x0, P0):
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.shape != (NOMINAL_DIM,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0: expected a finite nominal state (16,), got shape {x0.shape}")
    x0 = x0.copy()
    x0[3:7] /= np.linalg.norm(x0[3:7])
    P0 = np.ascontiguousarray(P0, dtype=float)
    if P0.shape != (ERROR_DIM, ERROR_DIM) or not np.allclose(P0, P0.T):
        raise ValueError("P0: expected a symmetric (15, 15) covariance")
    if np.linalg.eigvalsh(P0).min() < 0:
        raise ValueError("P0: must be positive semi-definite")
    return x0, P0


MAX_EXTRAPOLATION_S = 0.1
"""Longest extrapolation (s) of an estimate past its IMU sample (:meth:`OnlineFilter.estimate`)."""


def _tau(t: float, t_sample: float) -> float:
    tau = float(t) - t_sample
    if not (-1e-12 <= tau <= MAX_EXTRAPOLATION_S):
        raise ValueError(f"t: {t} s must lie within {MAX_EXTRAPOLATION_S} s after the IMU "
                         f"sample used "
                         f"({t_sample} s)")
    return max(tau, 0.0)


@njit(cache=True)
def _extrapolate_batch(x16, P15, gyro, accel, tau, cfg, x13, P12):
    """13-states (K, 13) and covariances (K, 12, 12) of nominal states x16 (K, 16)
    extrapolated by tau (K,) s each with its IMU reading gyro, accel (K, 3) held
    (strapdown: p += v τ + ½ a τ², v += a τ, q ⊗ exp(ω τ); the covariance is not
    propagated). Compiled because the flight loop asks for five knots per control tick,
    where NumPy's per-call overhead was most of the cost."""
    _to_x13(x16, P15, gyro, cfg, x13, P12)
    R = np.empty((3, 3))
    q = np.empty(4)
    for k in range(x16.shape[0]):
        t = tau[k]
        if t == 0.0:
            continue
        for i in range(4):
            q[i] = x13[k, 3 + i]
        _rotmat(q, R)
        a = np.empty(3)
        for i in range(3):
            a[i] = (R[i, 0] * (accel[k, 0] - x16[k, 13]) + R[i, 1] * (accel[k, 1] - x16[k, 14])
                    + R[i, 2] * (accel[k, 2] - x16[k, 15]))
        a[2] += cfg[C_GRAVITY]
        for i in range(3):
            v = x13[k, 7 + i]
            x13[k, i] = x13[k, i] + v * t + 0.5 * a[i] * t * t
            x13[k, 7 + i] = v + a[i] * t
        _quat_mul_exp4(q[0], q[1], q[2], q[3], x13[k, 10] * t, x13[k, 11] * t,
                       x13[k, 12] * t, q)
        for i in range(4):
            x13[k, 3 + i] = q[i]


def _extrapolated(x16, P15, gyro, accel, tau, cfg):
    """One state of :func:`_extrapolate_batch`: (13,) and (12, 12)."""
    x13 = np.empty((1, 13))
    P12 = np.empty((1, 12, 12))
    _extrapolate_batch(np.ascontiguousarray(x16, dtype=float)[None],
                       np.ascontiguousarray(P15, dtype=float)[None],
                       np.ascontiguousarray(gyro, dtype=float)[None],
                       np.ascontiguousarray(accel, dtype=float)[None],
                       np.array([float(tau)]), cfg, x13, P12)
    return x13[0], P12[0]


def extrapolated_estimates(res: FilterResult, gyro: np.ndarray, accel: np.ndarray,
                           idx: np.ndarray, tau: np.ndarray,
                           config: EkfConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Estimates of ``res`` at samples ``idx`` (K,) extrapolated by ``tau`` (K,) s each
    (0 <= tau <= :data:`MAX_EXTRAPOLATION_S`) with that sample's reading ``gyro[idx]``,
    ``accel[idx]`` held, exactly as :meth:`OnlineFilter.update_at`. Returns
    ``(x13 (K, 13), P12 (K, 12, 12))``."""
    cfg = (config or EkfConfig()).pack()
    idx = np.asarray(idx, dtype=np.int64)
    tau = np.asarray(tau, dtype=float)
    if idx.shape != tau.shape or idx.ndim != 1:
        raise ValueError(f"idx, tau: expected equal (K,) shapes, got {idx.shape}, {tau.shape}")
    if tau.size and not (tau.min() >= 0.0 and tau.max() <= MAX_EXTRAPOLATION_S):
        raise ValueError(f"tau: must lie in [0, {MAX_EXTRAPOLATION_S}] s")
    X = np.empty((idx.shape[0], 13))
    C = np.empty((idx.shape[0], 12, 12))
    _extrapolate_batch(np.ascontiguousarray(res.x[idx]), np.ascontiguousarray(res.P[idx]),
                       np.ascontiguousarray(np.asarray(gyro, float)[idx]),
                       np.ascontiguousarray(np.asarray(accel, float)[idx]),
                       np.ascontiguousarray(tau), cfg, X, C)
    return X, C


class OnlineFilter:
    """Stateful onboard filter: feed measurement segments, read the estimate.

    ``x0`` (16,) nominal state at the first IMU sample (see
    :func:`nominal_from_x13`), ``P0`` (15, 15) (default
    :func:`initial_covariance`), ``keep_history`` store the whole history for
    :func:`aerobat.estimation.smoother.rts_smooth` (≈ 5.6 kB per IMU sample,
    ≈ 1.9 MB per flight second at 333 Hz); otherwise only a ring buffer of
    ``max_delay_s`` is kept.
    """

    def __init__(self, x0: np.ndarray, P0: np.ndarray | None = None,
                 config: EkfConfig | None = None, keep_history: bool = False):
        self.config = config or EkfConfig()
        if P0 is None:
            P0 = initial_covariance(self.config)
        self._x0, self._P0 = _check_init(x0, P0)
        self._cfg = self.config.pack()
        self.keep_history = bool(keep_history)
        ring = int(math.ceil(self.config.max_delay_s * self.config.imu_rate_hz * 1.25)) + 8
        self._cap = 1024 if keep_history else ring
        self._alloc(self._cap)
        self._ctr = np.zeros(4, dtype=np.int64)
        self._pending = [np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros(0)]
        self._last_x = self._x0.copy()
        self._last_P = self._P0.copy()
        self._last_gyro = np.zeros(3)
        self._last_accel = np.zeros(3)
        self._last_t = math.nan

    def _alloc(self, cap: int, old=None) -> None:
        new = dict(ht=np.zeros(cap), himu=np.zeros((cap, 9)), hxpr=np.zeros((cap, 16)),
                   hPpr=np.zeros((cap, 15, 15)), hxpo=np.zeros((cap, 16)),
                   hPpo=np.zeros((cap, 15, 15)), hF=np.zeros((cap, 15, 15)),
                   hcam=np.zeros((cap, 6)))
        if old is not None:
            n = old["ht"].shape[0]
            for k in new:
                new[k][:n] = old[k]
        self._h = new

    @property
    def n_samples(self) -> int:
        """IMU samples processed so far."""
        return int(self._ctr[0])

    @property
    def time(self) -> float:
        """Time (s) of the last IMU sample processed (NaN before the first)."""
        return self._last_t

    def update(self, meas: Measurements) -> FilterResult:
        """Process one segment (new IMU samples, newly delivered fixes); one compiled call.

        Fixes delivered after the segment's last IMU sample wait for the next
        call.  Returns the onboard estimates at the segment's IMU samples
        (``history`` None)."""
        meas = Measurements(*meas).validated()
        self._seg_gyro, self._seg_accel = meas.gyro, meas.accel
        m = meas.imu_t.shape[0]
        if m and not math.isnan(self._last_t) and meas.imu_t[0] <= self._last_t:
            raise ValueError("imu_t: segment must start after the last processed sample")
        new = [meas.vision_t, meas.vision_t_capture, meas.vision_p, meas.vision_var]
        if self._pending[0].shape[0]:
            fix = [np.concatenate([a, b]) for a, b in zip(self._pending, new, strict=True)]
        else:
            fix = new
        if self.keep_history and self.n_samples + m > self._cap:
            newcap = max(2 * self._cap, self.n_samples + m)
            self._alloc(newcap, self._h)
            self._cap = newcap
        h = self._h
        out_x = np.empty((m, 16))
        out_P = np.empty((m, 15, 15))
        used = _filter_segment(meas.imu_t, meas.gyro, meas.accel, meas.mag, *fix,
                               self._x0, self._P0, self._cfg, h["ht"], h["himu"], h["hxpr"],
                               h["hPpr"], h["hxpo"], h["hPpo"], h["hF"], h["hcam"], self._ctr,
                               out_x, out_P)
        self._pending = [f[used:] for f in fix]
        x13 = np.empty((m, 13))
        P12 = np.empty((m, 12, 12))
        _to_x13(out_x, out_P, meas.gyro, self._cfg, x13, P12)
        if m:
            self._last_x = out_x[-1].copy()
            self._last_P = out_P[-1].copy()
            self._last_gyro = meas.gyro[-1].copy()
            self._last_accel = meas.accel[-1].copy()
            self._last_t = float(meas.imu_t[-1])
        c = self._ctr
        return FilterResult(t=meas.imu_t, x=out_x, P=out_P, x13=x13, P12=P12, history=None,
                            n_fixes_used=int(c[1]), n_fixes_skipped=int(c[2]),
                            n_fixes_too_old=int(c[3]))

    def estimate(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Latest onboard 13-state (13,) and its error covariance (12, 12).

        With ``t`` (s, at or after the last IMU sample, at most 0.1 s later) the
        state is extrapolated to ``t`` with the last IMU reading held (strapdown;
        the covariance is the last sample's): use it to read the estimate at a
        control instant that falls between IMU samples."""
        if t is None or math.isnan(self._last_t):
            return _extrapolated(self._last_x, self._last_P, self._last_gyro, self._last_accel,
                                 0.0, self._cfg)
        return _extrapolated(self._last_x, self._last_P, self._last_gyro, self._last_accel,
                             _tau(t, self._last_t), self._cfg)

    def update_at(self, meas: Measurements,
                  t_out: np.ndarray) -> tuple[FilterResult, np.ndarray, np.ndarray]:
        """:meth:`update`, then the onboard estimates at times ``t_out`` (K,) s.

        Each is the latest IMU sample strictly before ``t`` (this segment's or the
        previous one's; at ``t`` itself only for the flight's first sample), extrapolated
        to ``t`` as in :meth:`estimate` -- e.g. the World's simulation knots inside the
        segment. Strictly before: a sample falling exactly on a knot reads the sticks
        applied from that knot on, so the world delivers it with the next segment; the
        rule makes the estimate at a knot independent of how the flight is segmented.
        Returns ``(result, x13 (K, 13), P12 (K, 12, 12))``."""
        prev = (self._last_t, self._last_x, self._last_P, self._last_gyro, self._last_accel)
        res = self.update(meas)
        t_out = np.atleast_1d(np.asarray(t_out, dtype=float))
        g, acc = self._seg_gyro, self._seg_accel
        K = t_out.shape[0]
        idx = np.searchsorted(res.t, t_out, side="left") - 1
        if K and math.isnan(prev[0]) and res.t.shape[0]:
            idx[(idx < 0) & (t_out == res.t[0])] = 0  # the flight's first sample, at t
        x16 = np.empty((K, 16))
        P15 = np.empty((K, 15, 15))
        gk = np.empty((K, 3))
        ak = np.empty((K, 3))
        tau = np.empty(K)
        for k in range(K):
            i, t = int(idx[k]), float(t_out[k])
            if i >= 0:
                x16[k], P15[k], gk[k], ak[k] = res.x[i], res.P[i], g[i], acc[i]
                tau[k] = _tau(t, float(res.t[i]))
            elif not math.isnan(prev[0]):
                x16[k], P15[k], gk[k], ak[k] = prev[1], prev[2], prev[3], prev[4]
                tau[k] = _tau(t, prev[0])
            else:
                raise ValueError(f"t_out: {t} s is before the first IMU sample")
        X = np.empty((K, 13))
        C = np.empty((K, 12, 12))
        _extrapolate_batch(x16, P15, gk, ak, tau, self._cfg, X, C)
        return res, X, C

    @property
    def nominal(self) -> np.ndarray:
        """Latest nominal state (16,) (p, q, v, b_g, b_a)."""
        return self._last_x.copy()

    @property
    def nominal_covariance(self) -> np.ndarray:
        """Its error covariance (15, 15) ``[δp, δθ, δv, δb_g, δb_a]`` (a copy)."""
        return self._last_P.copy()

    def history(self, copy: bool = True) -> FilterHistory:
        """The final filter history of every sample so far (needs ``keep_history``).

        ``copy=False`` returns views of the internal buffers (valid until the
        next :meth:`update`)."""
        if not self.keep_history:
            raise ValueError("keep_history: the filter was created without history")
        n = self.n_samples
        h = self._h
        c = (lambda a: a.copy()) if copy else (lambda a: a)
        return FilterHistory(t=c(h["ht"][:n]), x_prior=c(h["hxpr"][:n]),
                             P_prior=c(h["hPpr"][:n]), x_post=c(h["hxpo"][:n]),
                             P_post=c(h["hPpo"][:n]), F=c(h["hF"][:n]),
                             gyro=c(h["himu"][:n, 0:3]))


def run_filter(meas: Measurements, x0: np.ndarray, P0: np.ndarray | None = None,
               config: EkfConfig | None = None, keep_history: bool = True) -> FilterResult:
    """Filter a whole flight in one compiled call (pure: no state survives).

    ``meas`` :class:`Measurements`, ``x0`` (16,) nominal state at the first
    IMU sample, ``P0`` (15, 15).  Returns the onboard estimates at every IMU
    sample and, with ``keep_history``, the final history for smoothing.
    Bit-identical to feeding the same data to :class:`OnlineFilter` in segments.
    """
    meas = Measurements(*meas).validated()
    f = OnlineFilter(x0, P0, config, keep_history=keep_history)
    if keep_history:
        f._alloc(max(1, meas.imu_t.shape[0]))
        f._cap = max(1, meas.imu_t.shape[0])
    r = f.update(meas)
    return r._replace(history=f.history(copy=False) if keep_history else None)


# ---------------------------------------------------------------------------------------
# Python-callable single steps (for tests and tools)
# ---------------------------------------------------------------------------------------
def propagate_nominal(x: np.ndarray, g0, a0, g1, a1, dt: float,
                      config: EkfConfig | None = None) -> np.ndarray:
    """Nominal state (16,) after one IMU step (see the module docstring)."""
    cfg = (config or EkfConfig()).pack()
    xo = np.empty(16)
    Po = np.empty((15, 15))
    F = np.empty((15, 15))
    _propagate(np.asarray(x, float), np.zeros((15, 15)), np.asarray(g0, float),
               np.asarray(a0, float), np.asarray(g1, float), np.asarray(a1, float),
               float(dt), cfg, xo, Po, F, np.empty((15, 15)), np.empty((15, 15)), np.empty(6),
               np.empty((10, 3, 3)), np.empty((6, 3)), np.empty((15, 16), dtype=np.int64))
    return xo


def transition_matrix(x: np.ndarray, g0, a0, g1, a1, dt: float,
                      config: EkfConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Transition matrix F (15, 15) and process noise Q (15, 15) of one IMU step."""
    cfg = (config or EkfConfig()).pack()
    xo = np.empty(16)
    Po = np.empty((15, 15))
    F = np.empty((15, 15))
    _propagate(np.asarray(x, float), np.zeros((15, 15)), np.asarray(g0, float),
               np.asarray(a0, float), np.asarray(g1, float), np.asarray(a1, float),
               float(dt), cfg, xo, Po, F, np.empty((15, 15)), np.empty((15, 15)), np.empty(6),
               np.empty((10, 3, 3)), np.empty((6, 3)), np.empty((15, 16), dtype=np.int64))
    return F, Po


def propagate_step(x: np.ndarray, P: np.ndarray, g0, a0, g1, a1, dt: float,
                   config: EkfConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One IMU step of the nominal state (16,) and covariance (15, 15): ``(x', F P Fᵀ + Q)``."""
    cfg = (config or EkfConfig()).pack()
    xo = np.empty(16)
    Po = np.empty((15, 15))
    F = np.empty((15, 15))
    _propagate(np.asarray(x, float), np.ascontiguousarray(P, dtype=float),
               np.asarray(g0, float), np.asarray(a0, float), np.asarray(g1, float),
               np.asarray(a1, float), float(dt), cfg, xo, Po, F, np.empty((15, 15)),
               np.empty((15, 15)), np.empty(6), np.empty((10, 3, 3)), np.empty((6, 3)),
               np.empty((15, 16), dtype=np.int64))
    return xo, Po


def mag_jacobian(x: np.ndarray, config: EkfConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Predicted magnetometer reading h (3,) and H = ∂h/∂δx (3, 15) at nominal x (16,)."""
    c = config or EkfConfig()
    R = np.empty((3, 3))
    _rotmat(np.asarray(x[3:7], float), R)
    h = R.T @ np.asarray(c.mag_ned, float)
    H = np.zeros((3, 15))
    H[:, 3:6] = np.array([[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]])
    return h, H


def camera_jacobian(x: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Predicted camera fix h = p + v tau (3,) and H (3, 15) at nominal x (16,)."""
    x = np.asarray(x, float)
    H = np.zeros((3, 15))
    H[:, 0:3] = np.eye(3)
    H[:, 6:9] = tau * np.eye(3)
    return x[0:3] + x[7:10] * tau, H
