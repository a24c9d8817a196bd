"""Filter + smoother over a whole flight's sensor streams, sampled at the log's times.

Learning side (no ``aerobat.sim``).  :func:`estimate_flight` is what a log
re-estimation (``aerobat estimate LOG``) or the World's end-of-flight export
needs: the onboard filter stream (causal: at a log time ``t`` the estimate of
the latest IMU sample ``< t`` extrapolated to ``t`` with that sample's reading held,
exactly what :meth:`OnlineFilter.update_at` gives the World's controller at its
simulation knots) and the post-flight smoother stream
(interpolated), both with covariances, plus :func:`log_extras` naming them as
FlightLog extras.  :func:`align_initial_state` gives a starting state from the
first second of data (TRIAD on the mean accelerometer and magnetometer
readings, first valid camera fix, zero velocity) for flights that start at
rest or in a steady hover, as the real helicopter's did.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerobat.estimation.ekf import (
    MAX_EXTRAPOLATION_S,
    EkfConfig,
    FilterResult,
    Measurements,
    extrapolated_estimates,
    nominal_from_x13,
    run_filter,
)
from aerobat.estimation.smoother import SmootherResult, resample_x13, rts_smooth
from aerobat.geometry import rotmat_to_quat

__all__ = ["LogEstimates", "estimate_flight", "log_extras", "align_initial_state",
           "causal_index"]


class LogEstimates(NamedTuple):
    """Estimates at the log times ``t`` (T,) s.

    ``x_filter`` (T, 13) onboard filter (causal: the latest IMU sample strictly before
    each log time, extrapolated to it as the onboard filter does), ``P_filter`` (T, 12, 12);
    ``x_smoother`` (T, 13), ``P_smoother`` (T, 12, 12) (covariances of the error
    ``[δp, δθ, δv, δω]`` of the nearest IMU sample); ``filter`` / ``smoother``
    the full IMU-rate results.
    """

    t: np.ndarray
    x_filter: np.ndarray
    P_filter: np.ndarray
    x_smoother: np.ndarray
    P_smoother: np.ndarray
    filter: FilterResult
    smoother: SmootherResult


def causal_index(t_query: np.ndarray, t: np.ndarray, strict: bool = False) -> np.ndarray:
    """Index of the latest sample of ``t`` (N,) at or before each ``t_query`` (strictly
    before with ``strict``; clamped to 0)."""
    side = "left" if strict else "right"
    return np.clip(np.searchsorted(t, t_query, side=side) - 1, 0, len(t) - 1)


def align_initial_state(meas: Measurements, duration_s: float = 1.0,
                        config: EkfConfig | None = None) -> np.ndarray:
    """Nominal state (16,) from the first ``duration_s`` of a flight at rest/hover.

    Attitude by TRIAD from the mean specific force (up = -f/|f|) and the mean
    magnetometer reading against NED gravity and ``config.mag_ned``; position
    the first camera fix with variance below ``config.camera_skip_var_m2``;
    velocity and biases zero.  Raises ValueError without data to align on.
    """
    cfg = config or EkfConfig()
    meas = Measurements(*meas).validated()
    sel = meas.imu_t <= meas.imu_t[0] + duration_s if meas.imu_t.size else np.zeros(0, bool)
    if not np.any(sel):
        raise ValueError("meas: no IMU samples to align on")
    f = meas.accel[sel].mean(axis=0)
    m = meas.mag[sel].mean(axis=0)
    ok = meas.vision_var < cfg.camera_skip_var_m2
    if not np.any(ok):
        raise ValueError("meas: no valid camera fix to take the initial position from")

    def triad(down, mag):
        t1 = down / np.linalg.norm(down)
        t2 = np.cross(t1, mag)
        t2 /= np.linalg.norm(t2)
        return np.column_stack([t1, t2, np.cross(t1, t2)])

    B = triad(-f, m)
    W = triad(np.array([0.0, 0.0, 1.0]), np.asarray(cfg.mag_ned, float))
    R = W @ B.T
    x13 = np.zeros(13)
    x13[0:3] = meas.vision_p[np.argmax(ok)]
    x13[3:7] = rotmat_to_quat(np.ascontiguousarray(R))
    return nominal_from_x13(x13)


def estimate_flight(meas: Measurements, t_log: np.ndarray, x0: np.ndarray | None = None,
                    P0: np.ndarray | None = None,
                    config: EkfConfig | None = None) -> LogEstimates:
    """Run the filter (one compiled call) and the RTS smoother over a flight.

    ``meas`` the sensor streams, ``t_log`` (T,) s the log's times, ``x0`` (16,)
    initial nominal state at the first IMU sample (default
    :func:`align_initial_state`), ``P0`` (15, 15) (default from ``config``).
    Log times before the first IMU sample get that sample's estimate; a log time more
    than ``MAX_EXTRAPOLATION_S`` (0.1 s) after the latest IMU sample raises ValueError.
    """
    meas = Measurements(*meas).validated()
    t_log = np.asarray(t_log, dtype=float)
    if t_log.ndim != 1 or t_log.size == 0:
        raise ValueError(f"t_log: expected a non-empty (T,) array, got shape {t_log.shape}")
    if meas.imu_t.size < 2:
        raise ValueError("meas: need at least two IMU samples")
    if x0 is None:
        x0 = align_initial_state(meas, config=config)
    res = run_filter(meas, x0, P0, config, keep_history=True)
    sm = rts_smooth(res.history, config)
    i = causal_index(t_log, res.t, strict=True)  # as OnlineFilter.update_at
    gap = t_log - res.t[i]
    if np.any(gap > MAX_EXTRAPOLATION_S):
        k = int(np.argmax(gap > MAX_EXTRAPOLATION_S))
        raise ValueError(f"t_log: {t_log[k]} s is {gap[k]:.3f} s after the latest IMU sample "
                         f"(at most {MAX_EXTRAPOLATION_S} s)")
    cfg = config or EkfConfig()
    x_f, P_f = extrapolated_estimates(res, meas.gyro, meas.accel, i, np.maximum(gap, 0.0), cfg)
    j = np.clip(np.searchsorted(res.t, t_log), 0, len(res.t) - 1)
    return LogEstimates(t=t_log, x_filter=x_f, P_filter=P_f,
                        x_smoother=resample_x13(t_log, sm.t, sm.x13), P_smoother=sm.P12[j],
                        filter=res, smoother=sm)


def log_extras(est: LogEstimates) -> dict[str, np.ndarray]:
    """FlightLog extras at the log rate: ``x_filter`` (T, 13), ``P_filter_diag`` (T, 12),
    ``x_smoother`` (T, 13), ``P_smoother_diag`` (T, 12) (error-state variances, SI units
    of ``[δp m, δθ rad, δv m/s, δω rad/s]`` squared)."""
    return {"x_filter": np.ascontiguousarray(est.x_filter),
            "P_filter_diag": np.ascontiguousarray(np.diagonal(est.P_filter, axis1=1, axis2=2)),
            "x_smoother": np.ascontiguousarray(est.x_smoother),
            "P_smoother_diag": np.ascontiguousarray(np.diagonal(est.P_smoother, axis1=1,
                                                                axis2=2))}
