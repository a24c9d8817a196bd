"""Onboard sensors of the simulated helicopter (world side), seeded.

What the real helicopter of the paper carried: a Microstrain 3DM-GX1
(three-axis gyroscope, accelerometer and magnetometer, all sampled at 333 Hz)
and a ground-based camera system giving position fixes.  This module turns a
true flight -- full world states at the simulation rate plus the sticks and
wind that produced them -- into those measurement streams.

Truth between simulation knots
------------------------------
The IMU period (1/333 s = 3.003 ms) does not divide the simulation step
(0.01 s), so IMU samples fall between the knots of the truth trajectory.  We
do **not** require ``dt`` to divide the IMU period (that would forbid the
real 333 Hz rate at the default 100 Hz simulation) and we do not interpolate
the states linearly (that would make the gyro/accelerometer inconsistent with
the trajectory, i.e. make dead-reckoning drift for a reason the real sensor
does not have).  Instead the state at sample time ``t = t_k + tau`` is
obtained by **one RK4 step of length tau from knot k with the sticks and wind
held over that simulation step** -- exactly the zero-order-hold dynamics the
simulator integrates (``tau = 0`` gives the knot, ``tau = dt`` reproduces the
next knot bit for bit when the rollout used ``substeps = 1``).  The true
specific force is then exact for that state:
``f_b = R(q)ᵀ (dv_w/dt - [0, 0, g])`` with ``dv_w/dt`` from
:func:`aerobat.sim.dynamics.derivative`.  The accelerometer sits at the CG.

Sensor models (per axis, body frame)
------------------------------------
* gyro   ``y = sat((1 + s_g) ω + b_g + n_g)``,  ``b_g`` random walk;
* accel  ``y = sat((1 + s_a) f + b_a + n_a)``,  ``b_a`` random walk;
* magnetometer ``y = R(q)ᵀ m_w + n_m`` with ``m_w`` a unit vector in NED;
* white noises are given as densities; the per-sample standard deviation is
  ``density / sqrt(T_imu)``; the bias walks ``b_{i+1} = b_i + walk sqrt(T_i) ξ``
  (``T_i`` the time to the next sample); scale errors ``s`` are constant per
  flight, drawn once, N(0, scale_std²);
* saturation: the 3DM-GX1 gyro's smallest range is ±300 °/s, which a
  continuous flip (≈ 2 rev/s peak) exceeds; our default is the ±1200 °/s
  option (20.9 rad/s) so aerobatics normally stay in range; the accelerometer
  defaults to ±10 g.  Saturated samples are clipped to the range (the filter
  detects them by value).
* IMU samples may be lost on the radio link (``imu_loss_prob``), as on the
  real helicopter; lost samples are simply absent from the stream.
* camera: fixes of the CG position (NED, m) at ``camera_rate_hz``, captured at
  ``c_j = j / camera_rate_hz``, noise ``camera_noise_m`` per axis, delivered at
  ``c_j + camera_latency_s``.  While the helicopter is outside the cameras'
  box ``camera_box_center ± camera_box_half_size`` or inside one of the
  ``camera_dropouts`` time windows, the fix repeats the last valid position
  and reports variance ``camera_dropout_var_m2`` (1000 m², as the real system).

Streams and seeding
-------------------
:func:`generate_sensors` runs over a whole flight; :class:`SensorStream`
produces the same streams segment by segment (for the online World) and is
bit-identical to the batch function for any segmentation.  IMU sample ``i``
has time ``i / imu_rate_hz``; a segment of knots ``k0 .. k0+n`` yields the
samples with times in ``[k0 dt, (k0+n) dt)`` and the camera fixes whose
*delivery* time lies in that interval (captured earlier, possibly in a
previous segment).  Randomness: the given Generator is split into
independent child generators per channel (scale/initial bias, gyro noise,
gyro walk, accel noise, accel walk, magnetometer, camera, loss), each drawn
sample by sample in time order, which is what makes segmenting irrelevant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numba import njit

from aerobat.sim import params as P
from aerobat.sim.dynamics import derivative_into
from aerobat.sim.integrate import rk4_step_into
from aerobat.sim.state import NRIGID, NX

__all__ = ["SensorConfig", "SensorData", "SensorStream", "generate_sensors",
           "DEFAULT_MAG_NED", "imu_sample_times"]

DEFAULT_MAG_NED = (0.5, 0.0, 0.8660254037844386)
"""Unit Earth-field direction in NED (inclination 60° down, declination 0)."""


def _pos(value, name: str, allow_zero: bool = False) -> float:
    v = float(value)
    ok = v >= 0.0 if allow_zero else v > 0.0
    if not (math.isfinite(v) and ok):
        raise ValueError(f"SensorConfig.{name}: must be {'>= 0' if allow_zero else '> 0'}, "
                         f"got {value!r}")
    return v


@dataclass(frozen=True)
class SensorConfig:
    """Sensor suite parameters (SI units; body axes; NED world).

    IMU (3DM-GX1 class, all channels at ``imu_rate_hz``, Hz):

    * ``gyro_noise_density`` rad/s/√Hz (7e-4: 0.73 °/s rms per 333 Hz sample),
      ``gyro_bias_walk`` rad/s/√s, ``gyro_bias_init_std`` rad/s (initial bias),
      ``gyro_scale_std`` (-), ``gyro_range_radps`` rad/s (±1200 °/s default;
      the 3DM-GX1's smallest range is ±300 °/s = 5.24 rad/s);
    * ``accel_noise_density`` m/s²/√Hz, ``accel_bias_walk`` m/s²/√s,
      ``accel_bias_init_std`` m/s², ``accel_scale_std``, ``accel_range_mps2``
      (±10 g default);
    * ``mag_ned`` unit Earth-field direction (3,) NED, ``mag_noise_std`` (-,
      per component of the unit vector);
    * ``imu_loss_prob`` probability that a sample is lost on the link.

    Camera system: ``camera_rate_hz`` Hz, ``camera_latency_s`` s,
    ``camera_noise_m`` m (1σ per axis), field of view as a box
    ``camera_box_center`` ± ``camera_box_half_size`` (m, NED),
    ``camera_dropouts`` extra time windows ((t0, t1), ...) s without fixes,
    ``camera_dropout_var_m2`` reported variance when there is no fix.
    """

    imu_rate_hz: float = 333.0
    gyro_noise_density: float = 7e-4
    gyro_bias_walk: float = 2e-4
    gyro_bias_init_std: float = 0.02
    gyro_scale_std: float = 0.002
    gyro_range_radps: float = math.radians(1200.0)
    accel_noise_density: float = 5e-3
    accel_bias_walk: float = 1e-3
    accel_bias_init_std: float = 0.1
    accel_scale_std: float = 0.002
    accel_range_mps2: float = 10.0 * 9.81
    mag_ned: tuple[float, float, float] = DEFAULT_MAG_NED
    mag_noise_std: float = 0.01
    imu_loss_prob: float = 0.0
    camera_rate_hz: float = 30.0
    camera_latency_s: float = 0.05
    camera_noise_m: float = 0.03
    camera_box_center: tuple[float, float, float] = (0.0, 0.0, -10.0)
    camera_box_half_size: tuple[float, float, float] = (20.0, 20.0, 15.0)
    camera_dropouts: tuple[tuple[float, float], ...] = ()
    camera_dropout_var_m2: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("imu_rate_hz", "gyro_range_radps", "accel_range_mps2", "camera_rate_hz",
                     "camera_dropout_var_m2"):
            _pos(getattr(self, name), name)
        for name in ("gyro_noise_density", "gyro_bias_walk", "gyro_bias_init_std",
                     "gyro_scale_std", "accel_noise_density", "accel_bias_walk",
                     "accel_bias_init_std", "accel_scale_std", "mag_noise_std",
                     "camera_latency_s", "camera_noise_m"):
            _pos(getattr(self, name), name, allow_zero=True)
        if not (0.0 <= self.imu_loss_prob < 1.0):
            raise ValueError(f"SensorConfig.imu_loss_prob: must be in [0, 1), "
                             f"got {self.imu_loss_prob!r}")
        m = np.asarray(self.mag_ned, dtype=float)
        if m.shape != (3,) or not np.all(np.isfinite(m)) or abs(np.linalg.norm(m) - 1.0) > 1e-6:
            raise ValueError("SensorConfig.mag_ned: expected a unit 3-vector (NED)")
        c = np.asarray(self.camera_box_center, dtype=float)
        h = np.asarray(self.camera_box_half_size, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError("SensorConfig.camera_box_center: expected 3 finite values (m)")
        if h.shape != (3,) or not np.all(h > 0):
            raise ValueError("SensorConfig.camera_box_half_size: expected 3 positive values (m)")
        for w in self.camera_dropouts:
            if len(w) != 2 or not (w[0] <= w[1]):
                raise ValueError("SensorConfig.camera_dropouts: expected (t0, t1) pairs, t0<=t1")

    def noiseless(self) -> SensorConfig:
        """The same suite with every noise, bias, scale error and loss set to zero."""
        zero = {f.name: 0.0 for f in fields(self)
                if f.name.endswith(("_density", "_walk", "_init_std", "_scale_std", "_noise_std",
                                    "_noise_m", "_loss_prob"))}
        return _replace(self, **zero)

    def to_dict(self) -> dict:
        """JSON-friendly dict of the fields."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["mag_ned"] = list(self.mag_ned)
        d["camera_box_center"] = list(self.camera_box_center)
        d["camera_box_half_size"] = list(self.camera_box_half_size)
        d["camera_dropouts"] = [list(w) for w in self.camera_dropouts]
        return d


def _replace(cfg: SensorConfig, **kw) -> SensorConfig:
    from dataclasses import replace
    return replace(cfg, **kw)


class SensorData(NamedTuple):
    """Sensor streams of one flight or segment (time-first, SI units).

    IMU (N samples): ``imu_t`` (N,) s; ``gyro`` (N, 3) rad/s body;
    ``accel`` (N, 3) m/s² specific force, body; ``mag`` (N, 3) unit field,
    body.  World-side truth at the same samples (never for the learning side):
    ``gyro_bias`` (N, 3) rad/s, ``accel_bias`` (N, 3) m/s², ``x_true`` (N, 13)
    rigid-body truth at the sample times.
    Camera (M fixes): ``vision_t`` (M,) s delivery time, ``vision_t_capture``
    (M,) s, ``vision_p`` (M, 3) m NED, ``vision_var`` (M,) m² (per axis;
    ``camera_dropout_var_m2`` when there was no fix).
    """

    imu_t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    x_true: np.ndarray
    vision_t: np.ndarray
    vision_t_capture: np.ndarray
    vision_p: np.ndarray
    vision_var: np.ndarray

    @staticmethod
    def concatenate(parts) -> SensorData:
        """Join segments in time order into one :class:`SensorData`."""
        parts = list(parts)
        if not parts:
            raise ValueError("parts: need at least one SensorData")
        return SensorData(*[np.concatenate([getattr(p, f) for p in parts])
                            for f in SensorData._fields])

    def to_extras(self, include_truth: bool = False) -> dict[str, np.ndarray]:
        """FlightLog extras: ``imu.t``, ``imu.gyro_radps``, ``imu.accel_mps2``,
        ``imu.mag_unit``, ``vision.t``, ``vision.t_capture_s``, ``vision.p_m``,
        ``vision.var_m2``; with ``include_truth`` also ``imu.true_gyro_bias_radps``,
        ``imu.true_accel_bias_mps2`` (world-side evaluation only)."""
        d = {"imu.t": self.imu_t, "imu.gyro_radps": self.gyro, "imu.accel_mps2": self.accel,
             "imu.mag_unit": self.mag, "vision.t": self.vision_t,
             "vision.t_capture_s": self.vision_t_capture, "vision.p_m": self.vision_p,
             "vision.var_m2": self.vision_var}
        if include_truth:
            d["imu.true_gyro_bias_radps"] = self.gyro_bias
            d["imu.true_accel_bias_mps2"] = self.accel_bias
        return {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in d.items()}


def imu_sample_times(n: int, rate_hz: float) -> np.ndarray:
    """Times ``i / rate_hz`` (s) of IMU samples ``i = 0 .. n-1`` (before losses)."""
    return np.arange(n) / float(rate_hz)


@njit(cache=True)
def _knot_of(t, dt):
    """Simulation step index k with t in [k dt, (k+1) dt) (robust to rounding)."""
    k = math.floor(t / dt + 1e-9)
    return k


@njit(cache=True)
def _truth_at(XF, U, W, p, dt, k_local, tau, gravity, out_x, out_f,
              xs, k1, k2, k3, k4, tmp, dx):
    """State at knot ``k_local`` + tau (RK4 partial step) into out_x (NX,) and
    the true specific force (body) into out_f (3,)."""
    if tau <= 0.0:
        for i in range(XF.shape[1]):
            out_x[i] = XF[k_local, i]
    else:
        for i in range(XF.shape[1]):
            xs[i] = XF[k_local, i]
        rk4_step_into(xs, U[k_local], W[k_local], p, tau, out_x, k1, k2, k3, k4, tmp)
    derivative_into(out_x, U[k_local], W[k_local], p, dx)
    ax = dx[7]
    ay = dx[8]
    az = dx[9] - gravity
    w, x, y, z = out_x[3], out_x[4], out_x[5], out_x[6]
    # R^T a
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    r10 = 2.0 * (x * y + w * z)
    r11 = 1.0 - 2.0 * (x * x + z * z)
    r12 = 2.0 * (y * z - w * x)
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    out_f[0] = r00 * ax + r10 * ay + r20 * az
    out_f[1] = r01 * ax + r11 * ay + r21 * az
    out_f[2] = r02 * ax + r12 * ay + r22 * az


@njit(cache=True)
def _imu_kernel(XF, U, W, p, dt, k0, times, keep, mag_w, gyro_scale, accel_scale,
                gyro_range, accel_range, ng, nbg, na, nba, nm, walk_dt,
                bg, ba, out_gyro, out_accel, out_mag, out_bg, out_ba, out_x):
    """IMU samples at ``times`` (within the segment whose first knot is k0).

    ``ng, na, nm`` per-sample white noise (already scaled), ``nbg, nba`` unit
    normals for the bias walks, ``walk_dt`` (n, 2) the walk std per sample
    (gyro, accel).  ``bg``/``ba`` (3,) are the running biases, updated in
    place.  Only samples with ``keep[i]`` are written (compacted)."""
    nx = XF.shape[1]
    x = np.empty(nx)
    f = np.empty(3)
    xs = np.empty(nx)
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    tmp = np.empty(nx)
    dx = np.empty(nx)
    gravity = p[P.P_GRAVITY]
    j = 0
    for i in range(times.shape[0]):
        if keep[i]:
            k = _knot_of(times[i], dt)
            kl = k - k0
            tau = times[i] - k * dt
            if tau < 0.0:
                tau = 0.0
            if tau > dt:
                tau = dt
            _truth_at(XF, U, W, p, dt, kl, tau, gravity, x, f, xs, k1, k2, k3, k4, tmp, dx)
            for a in range(3):
                g = (1.0 + gyro_scale[a]) * x[10 + a] + bg[a] + ng[i, a]
                out_gyro[j, a] = min(gyro_range, max(-gyro_range, g))
                acc = (1.0 + accel_scale[a]) * f[a] + ba[a] + na[i, a]
                out_accel[j, a] = min(accel_range, max(-accel_range, acc))
                out_bg[j, a] = bg[a]
                out_ba[j, a] = ba[a]
            w_, qx, qy, qz = x[3], x[4], x[5], x[6]
            # magnetometer: R^T m_w
            mx, my, mz = mag_w[0], mag_w[1], mag_w[2]
            out_mag[j, 0] = ((1.0 - 2.0 * (qy * qy + qz * qz)) * mx
                             + 2.0 * (qx * qy + w_ * qz) * my
                             + 2.0 * (qx * qz - w_ * qy) * mz + nm[i, 0])
            out_mag[j, 1] = (2.0 * (qx * qy - w_ * qz) * mx
                             + (1.0 - 2.0 * (qx * qx + qz * qz)) * my
                             + 2.0 * (qy * qz + w_ * qx) * mz + nm[i, 1])
            out_mag[j, 2] = (2.0 * (qx * qz + w_ * qy) * mx
                             + 2.0 * (qy * qz - w_ * qx) * my
                             + (1.0 - 2.0 * (qx * qx + qy * qy)) * mz + nm[i, 2])
            for a in range(13):
                out_x[j, a] = x[a]
            j += 1
        # the bias walks on, whether or not the sample reached the ground
        for a in range(3):
            bg[a] += walk_dt[i, 0] * nbg[i, a]
            ba[a] += walk_dt[i, 1] * nba[i, a]
    return j


@njit(cache=True)
def _positions_kernel(XF, U, W, p, dt, k0, times, out):
    """True CG positions (n, 3) at ``times`` inside the segment starting at knot k0."""
    nx = XF.shape[1]
    x = np.empty(nx)
    f = np.empty(3)
    xs = np.empty(nx)
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    tmp = np.empty(nx)
    dx = np.empty(nx)
    gravity = p[P.P_GRAVITY]
    for i in range(times.shape[0]):
        k = _knot_of(times[i], dt)
        tau = min(dt, max(0.0, times[i] - k * dt))
        _truth_at(XF, U, W, p, dt, k - k0, tau, gravity, x, f, xs, k1, k2, k3, k4, tmp, dx)
        out[i, 0] = x[0]
        out[i, 1] = x[1]
        out[i, 2] = x[2]


def _params(airframe) -> np.ndarray:
    if isinstance(airframe, P.Airframe):
        return P.pack(airframe)
    p = np.ascontiguousarray(airframe, dtype=float)
    if p.shape != (P.NP,):
        raise ValueError(f"airframe: expected an Airframe or a packed vector ({P.NP},)")
    return p


class SensorStream:
    """Stateful, segment-by-segment sensor generator (bit-identical to the batch).

    ``config`` :class:`SensorConfig`, ``dt`` the simulation step (s),
    ``rng`` a ``numpy.random.Generator`` (split into per-channel children),
    ``airframe`` the world's airframe (for the specific force).  Call
    :meth:`push` with consecutive segments of the true flight; the first
    segment starts at t = 0.
    """

    def __init__(self, config: SensorConfig, dt: float, rng: np.random.Generator,
                 airframe=P.XCELL60):
        if not isinstance(config, SensorConfig):
            raise ValueError(f"config: expected a SensorConfig, got {type(config).__name__}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: must be a positive number of seconds, got {dt!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        self.config = config
        self.dt = float(dt)
        self._p = _params(airframe)
        (r_init, self._r_g, self._r_bg, self._r_a, self._r_ba, self._r_m, self._r_cam,
         self._r_loss) = rng.spawn(8)
        c = config
        self.gyro_scale = r_init.standard_normal(3) * c.gyro_scale_std
        self.accel_scale = r_init.standard_normal(3) * c.accel_scale_std
        self._bg = r_init.standard_normal(3) * c.gyro_bias_init_std
        self._ba = r_init.standard_normal(3) * c.accel_bias_init_std
        self._mag_w = np.asarray(c.mag_ned, dtype=float)
        self._imu_period = 1.0 / c.imu_rate_hz
        self._cam_period = 1.0 / c.camera_rate_hz
        self._box = (np.asarray(c.camera_box_center) - np.asarray(c.camera_box_half_size),
                     np.asarray(c.camera_box_center) + np.asarray(c.camera_box_half_size))
        self._i_next = 0        # next IMU sample index
        self._j_next = 0        # next camera capture index
        self._k = 0             # knot index of the first row of the next segment
        self._last_knot: np.ndarray | None = None
        self._pending: list[tuple[float, float, np.ndarray, float]] = []
        self._last_fix = np.zeros(3)

    @property
    def time(self) -> float:
        """Time (s) of the last knot pushed (start of the next segment)."""
        return self._k * self.dt

    def push(self, XF: np.ndarray, U: np.ndarray, W: np.ndarray | None = None) -> SensorData:
        """Sensor streams for one segment of truth.

        ``XF`` (n+1, NX) full states at knots ``k0 .. k0+n`` (``XF[0]`` must be
        the last knot of the previous segment, bit for bit), ``U`` (n, 4) sticks
        and ``W`` (n, 3) m/s NED wind held over each step (None: calm).
        Returns the IMU samples with times in ``[k0 dt, (k0+n) dt)`` and the
        camera fixes delivered in that interval.
        """
        XF = np.ascontiguousarray(XF, dtype=float)
        if XF.ndim != 2 or XF.shape[1] != NX or XF.shape[0] < 2:
            raise ValueError(f"XF: expected shape (n+1, {NX}) with n >= 1, got {XF.shape}")
        n = XF.shape[0] - 1
        U = np.ascontiguousarray(U, dtype=float)
        if U.shape != (n, 4):
            raise ValueError(f"U: expected shape ({n}, 4), got {U.shape}")
        W = np.zeros((n, 3)) if W is None else np.ascontiguousarray(W, dtype=float)
        if W.shape != (n, 3):
            raise ValueError(f"W: expected shape ({n}, 3), got {W.shape}")
        if not (np.isfinite(XF).all() and np.isfinite(U).all() and np.isfinite(W).all()):
            raise ValueError("XF: truth segment, sticks or wind contain non-finite values")
        if self._last_knot is not None and not (XF[0] == self._last_knot).all():
            raise ValueError("XF: first row must equal the last knot of the previous segment")
        c = self.config
        dt = self.dt
        k0 = self._k
        t_end = (k0 + n) * dt
        # ---- IMU ------------------------------------------------------------------
        i0 = self._i_next
        i1 = i0
        while math.floor((i1 * self._imu_period) / dt + 1e-9) < k0 + n:
            i1 += 1
        m = i1 - i0
        times = np.arange(i0, i1) * self._imu_period
        sq = math.sqrt(c.imu_rate_hz)
        ng = self._r_g.standard_normal((m, 3)) * (c.gyro_noise_density * sq)
        na = self._r_a.standard_normal((m, 3)) * (c.accel_noise_density * sq)
        nm = self._r_m.standard_normal((m, 3)) * c.mag_noise_std
        nbg = self._r_bg.standard_normal((m, 3))
        nba = self._r_ba.standard_normal((m, 3))
        keep = self._r_loss.random(m) >= c.imu_loss_prob
        walk = np.empty((m, 2))
        sp = math.sqrt(self._imu_period)
        walk[:, 0] = c.gyro_bias_walk * sp
        walk[:, 1] = c.accel_bias_walk * sp
        out = [np.empty((m, 3)) for _ in range(5)]
        out_x = np.empty((m, NRIGID))
        cnt = _imu_kernel(XF, U, W, self._p, dt, k0, times, keep, self._mag_w,
                          self.gyro_scale, self.accel_scale, c.gyro_range_radps,
                          c.accel_range_mps2, ng, nbg, na, nba, nm, walk, self._bg, self._ba,
                          *out, out_x)
        imu_t = times[keep]
        assert cnt == imu_t.shape[0]
        self._i_next = i1
        # ---- camera -----------------------------------------------------------------
        j0 = self._j_next
        j1 = j0
        while math.floor((j1 * self._cam_period) / dt + 1e-9) < k0 + n:
            j1 += 1
        ctimes = np.arange(j0, j1) * self._cam_period
        pos = np.empty((j1 - j0, 3))
        _positions_kernel(XF, U, W, self._p, dt, k0, ctimes, pos)
        noise = self._r_cam.standard_normal((j1 - j0, 3)) * c.camera_noise_m
        lo, hi = self._box
        for r in range(j1 - j0):
            tc = ctimes[r]
            seen = bool((pos[r] >= lo).all() and (pos[r] <= hi).all())
            for w0, w1 in c.camera_dropouts:
                if w0 <= tc < w1:
                    seen = False
            if seen:
                fix = pos[r] + noise[r]
                self._last_fix = fix.copy()
                var = c.camera_noise_m ** 2
            else:
                fix = self._last_fix.copy()
                var = c.camera_dropout_var_m2
            self._pending.append((tc + c.camera_latency_s, tc, fix, var))
        self._j_next = j1
        ready = [f for f in self._pending if f[0] < t_end]
        self._pending = [f for f in self._pending if f[0] >= t_end]
        self._k = k0 + n
        self._last_knot = XF[-1].copy()
        return SensorData(
            imu_t=imu_t, gyro=out[0][:cnt], accel=out[1][:cnt], mag=out[2][:cnt],
            gyro_bias=out[3][:cnt], accel_bias=out[4][:cnt], x_true=out_x[:cnt],
            vision_t=np.array([f[0] for f in ready], dtype=float),
            vision_t_capture=np.array([f[1] for f in ready], dtype=float),
            vision_p=np.array([f[2] for f in ready], dtype=float).reshape(-1, 3),
            vision_var=np.array([f[3] for f in ready], dtype=float))


def generate_sensors(config: SensorConfig, XF: np.ndarray, U: np.ndarray,
                     W: np.ndarray | None = None, dt: float = 0.01,
                     rng: np.random.Generator | None = None, airframe=P.XCELL60,
                     seed: int | None = None) -> SensorData:
    """Sensor streams of a whole flight (one :meth:`SensorStream.push`).

    ``XF`` (T+1, NX) true full states at the simulation rate from t = 0 (e.g.
    ``Rollout.x_full``, valid rows only), ``U`` (T, 4) sticks, ``W`` (T, 3)
    m/s NED wind or None, ``dt`` s.  Give ``rng`` or ``seed``.
    """
    if rng is None:
        if seed is None:
            raise ValueError("rng: give a numpy.random.Generator or a seed")
        rng = np.random.default_rng(seed)
    return SensorStream(config, dt, rng, airframe).push(XF, U, W)
