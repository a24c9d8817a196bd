"""Quality measures of a candidate trajectory (learned or baseline) against a reference.

Learning-side code: NumPy only (plus :mod:`aerobat.model` for the dynamics residual); it
never imports the pilot. The benchmark passes the pilot's intended trajectory as the
reference and the pilot's true warps; nothing here knows where they came from.

Trajectories are time-first: 13-states ``x`` (T, 13) ``[p (m, NED), q (body→world,
[w,x,y,z]), v (m/s, world), ω (rad/s, body)]`` and sticks ``u`` (T, 4), uniformly sampled
every ``dt`` s (:func:`resample_uniform` brings any sampling there first).

- :func:`align_to_reference`: DTW on position and a scaled sign-continuous quaternion
  (the attitude term makes in-place maneuvers alignable); :func:`tracking_errors` the RMS
  position (m) and attitude (rad) errors along it, each reference sample weighted once.
- :func:`dynamics_residual`: one-step prediction error of ``x`` under a model ``f`` plus
  an optional per-step bias β_t, as accelerations (m/s², rad/s²).
- :func:`jerk_rms` smoothness; :func:`in_place_deviation`; :func:`vertical_plane_distance`
  (RMS distance to the best vertical plane, by SVD); :func:`alignment_error_pairwise` and
  :func:`alignment_error_vs_plan` (recovery of true time warps, in demonstration samples).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerobat.trajectory.align import dtw_path

__all__ = [
    "TrackingErrors",
    "resample_uniform",
    "sign_continuous",
    "quat_angle",
    "align_to_reference",
    "tracking_errors",
    "dynamics_residual",
    "jerk_rms",
    "in_place_deviation",
    "vertical_plane_distance",
    "plane_distance",
    "alignment_error_pairwise",
    "alignment_error_vs_plan",
]


def _states(x, name="x") -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 13 or x.shape[0] < 1:
        raise ValueError(f"{name}: shape {x.shape}, expected (T, 13)")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: non-finite values")
    return x


def sign_continuous(q) -> np.ndarray:
    """Quaternions (T, 4) with signs flipped so consecutive ones have a non-negative dot."""
    q = np.array(q, dtype=np.float64)
    if len(q) > 1:
        flip = np.cumsum(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0) % 2 == 1
        q[1:][flip] *= -1.0
    return q


def quat_angle(qa, qb) -> np.ndarray:
    """Geodesic angle (T,) rad in [0, π] between unit quaternions (T, 4); sign-safe."""
    c = np.abs(np.einsum("ij,ij->i", np.asarray(qa, float), np.asarray(qb, float)))
    return 2.0 * np.arccos(np.clip(c, 0.0, 1.0))


def resample_uniform(t, x, dt: float, u=None):
    """Linear resampling of states (T, 13) (quaternions: sign-continuous lerp, normalised) and
    optionally sticks (T, 4) from times ``t`` (T,) s onto ``t[0] + k dt`` up to ``t[-1]``.

    Returns (t_new (K,), x_new (K, 13)[, u_new (K, 4)])."""
    t = np.asarray(t, float)
    x = _states(x)
    if t.shape != (x.shape[0],) or np.any(np.diff(t) <= 0):
        raise ValueError(f"t: shape {t.shape}, expected ({x.shape[0]},) strictly increasing")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: {dt} must be > 0")
    tn = t[0] + np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1) * dt
    xs = x.copy()
    xs[:, 3:7] = sign_continuous(x[:, 3:7])
    xn = np.stack([np.interp(tn, t, xs[:, i]) for i in range(13)], axis=1)
    xn[:, 3:7] /= np.linalg.norm(xn[:, 3:7], axis=1, keepdims=True)
    if u is None:
        return tn, xn
    u = np.asarray(u, float)
    if u.shape != (x.shape[0], 4):
        raise ValueError(f"u: shape {u.shape}, expected ({x.shape[0]}, 4)")
    un = np.stack([np.interp(tn, t, u[:, i]) for i in range(4)], axis=1)
    return tn, xn, un


def _features(x, attitude_scale_m):
    q = sign_continuous(x[:, 3:7])
    return np.hstack([x[:, 0:3], attitude_scale_m * q])


def align_to_reference(x, x_ref, *, attitude_scale_m: float = 3.0,
                       window: float | None = None) -> np.ndarray:
    """DTW path (K, 2) of index pairs ``(i into x, j into x_ref)`` between two trajectories
    sampled at the same dt: squared distance of position (m) plus ``attitude_scale_m`` ×
    quaternion (sign-continuous, the first ones sign-matched), Sakoe–Chiba ``window``
    (samples of x_ref around the diagonal; default 40 % of the longer length + 10)."""
    x = _states(x)
    x_ref = _states(x_ref, "x_ref")
    fa = _features(x, attitude_scale_m)
    fb = _features(x_ref, attitude_scale_m)
    if np.dot(fa[0, 3:7], fb[0, 3:7]) < 0:
        fa[:, 3:7] *= -1.0
    w = 0.4 * max(len(fa), len(fb)) + 10 if window is None else window
    path, _ = dtw_path(fa, fb, window=w)
    return path


class TrackingErrors(NamedTuple):
    """RMS errors after time alignment: position m, attitude rad (geodesic); both averaged
    per reference sample (each reference sample counts once, its matches averaged)."""

    rms_position_m: float
    rms_attitude_rad: float
    path: np.ndarray


def _per_ref_mean(values, j, M):
    s = np.bincount(j, weights=values, minlength=M)
    n = np.bincount(j, minlength=M)
    return s / np.maximum(n, 1)


def tracking_errors(x, x_ref, *, path=None, attitude_scale_m: float = 3.0,
                    window: float | None = None) -> TrackingErrors:
    """RMS position / attitude error of ``x`` against ``x_ref`` along ``path`` (default
    :func:`align_to_reference`); both (T, 13) at the same dt."""
    x = _states(x)
    x_ref = _states(x_ref, "x_ref")
    if path is None:
        path = align_to_reference(x, x_ref, attitude_scale_m=attitude_scale_m, window=window)
    i, j = path[:, 0], path[:, 1]
    dp2 = np.sum((x[i, 0:3] - x_ref[j, 0:3]) ** 2, axis=1)
    da2 = quat_angle(x[i, 3:7], x_ref[j, 3:7]) ** 2
    M = len(x_ref)
    return TrackingErrors(float(np.sqrt(np.mean(_per_ref_mean(dp2, j, M)))),
                          float(np.sqrt(np.mean(_per_ref_mean(da2, j, M)))), path)


def _step_fn(model):
    """A function ``step(x, u, bias, dt) -> x_next`` from a BodyAccelModel-like object (with
    ``.step``) or :class:`aerobat.model.CrudeModelParams`."""
    from aerobat.model import CrudeModelParams, crude_step

    if isinstance(model, CrudeModelParams):
        return lambda x, u, b, dt: crude_step(x, u, model, dt, b)
    if hasattr(model, "step"):
        return lambda x, u, b, dt: model.step(x, u, b, dt)
    raise ValueError(f"model: expected a BodyAccelModel or CrudeModelParams, got "
                     f"{type(model).__name__}")


def dynamics_residual(x, u, dt: float, model, bias=None) -> dict:
    """One-step consistency of a trajectory with the model ``f_t = f + β_t``.

    ``r_t = (x_{t+1} ⊟ f(x_t, u_t, β_t)) / dt`` (error state, geometry.state_difference) for
    t = 0..T-2; returns RMS norms of its velocity part ``lin_mps2`` (m/s², world) and rate
    part ``ang_radps2`` (rad/s², body), and of the kinematic parts ``pos_mps`` (m/s) and
    ``rot_radps`` (rad/s). ``bias``: (T-1, 6) or (T, 6) β_t (m/s² body, rad/s²), or None.
    """
    from aerobat.geometry import state_difference_batch

    x = _states(x)
    u = np.asarray(u, float)
    T = len(x)
    if u.shape != (T, 4) or T < 2:
        raise ValueError(f"u: shape {u.shape}, expected ({T}, 4) with T >= 2")
    if bias is not None:
        bias = np.asarray(bias, float)
        if bias.shape not in ((T - 1, 6), (T, 6)):
            raise ValueError(f"bias: shape {bias.shape}, expected ({T - 1}, 6) or ({T}, 6)")
    step = _step_fn(model)
    pred = np.empty((T - 1, 13))
    z = np.zeros(6)
    for t in range(T - 1):
        pred[t] = step(x[t], u[t], z if bias is None else bias[t], dt)
    e = state_difference_batch(pred, np.ascontiguousarray(x[1:])) / dt

    def rms(a):
        return float(np.sqrt(np.mean(np.sum(a * a, axis=1))))

    return {"lin_mps2": rms(e[:, 6:9]), "ang_radps2": rms(e[:, 9:12]),
            "pos_mps": rms(e[:, 0:3]), "rot_radps": rms(e[:, 3:6])}


def jerk_rms(x, dt: float) -> float:
    """RMS jerk (m/s³): norm of the second difference of world velocity over dt²."""
    x = _states(x)
    if len(x) < 3:
        raise ValueError("x: at least 3 samples needed for the jerk")
    j = np.diff(x[:, 7:10], n=2, axis=0) / dt ** 2
    return float(np.sqrt(np.mean(np.sum(j * j, axis=1))))


def in_place_deviation(p, point=None) -> float:
    """RMS distance (m) of positions ``p`` (T, 3) from ``point`` (3,) (default: their mean,
    the best fixed hover point)."""
    p = np.asarray(p, float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"p: shape {p.shape}, expected (T, 3)")
    c = p.mean(axis=0) if point is None else np.asarray(point, float)
    return float(np.sqrt(np.mean(np.sum((p - c) ** 2, axis=1))))


def vertical_plane_distance(p) -> tuple[float, np.ndarray]:
    """RMS distance (m) of positions (T, 3) to their best-fitting vertical plane, and its
    unit horizontal normal (3,) (NED, z = 0): SVD of the centred north–east coordinates."""
    p = np.asarray(p, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise ValueError(f"p: shape {p.shape}, expected (T >= 2, 3)")
    h = p[:, 0:2] - p[:, 0:2].mean(axis=0)
    _, s, vt = np.linalg.svd(h, full_matrices=False)
    n = np.array([vt[-1, 0], vt[-1, 1], 0.0])
    return float(s[-1] / np.sqrt(len(p))), n


def plane_distance(p) -> tuple[float, np.ndarray]:
    """RMS distance (m) of positions (T, 3) to their best-fitting plane (any orientation)
    and its unit normal (3,), by SVD."""
    p = np.asarray(p, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3:
        raise ValueError(f"p: shape {p.shape}, expected (T >= 3, 3)")
    _, s, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    return float(s[-1] / np.sqrt(len(p))), vt[-1]


def _check_tau(tau, name):
    tau = np.asarray(tau)
    if tau.ndim != 1 or len(tau) < 2 or np.any(np.diff(tau) < 0):
        raise ValueError(f"{name}: expected (N >= 2,) non-decreasing alignment")
    return tau.astype(np.float64)


def _true_clock(s, name):
    s = np.asarray(s, float)
    if s.ndim != 1 or len(s) < 2 or np.any(np.diff(s) <= 0):
        raise ValueError(f"{name}: expected (N >= 2,) strictly increasing plan times")
    return s


def alignment_error_pairwise(taus, true_clocks) -> float:
    """Mean alignment error (demonstration samples) implied between pairs of demonstrations.

    Each demonstration k has an estimated alignment ``taus[k]`` (N_k,) onto a common hidden
    time and a true clock ``true_clocks[k]`` (N_k,) (e.g. the pilot's plan time, s). For every
    ordered pair (k, l) and sample j of k, the true partner in l is where l's true clock
    equals ``true_clocks[k][j]``, the estimated one where l's alignment equals
    ``taus[k][j]`` (both by linear interpolation in l's sample index); the result is the
    mean absolute difference over samples whose true partner lies inside l. Independent of
    the hidden time axis' units, since only the correspondences are compared.
    """
    if len(taus) != len(true_clocks) or len(taus) < 2:
        raise ValueError("taus, true_clocks: need the same number (>= 2) of demonstrations")
    taus = [_check_tau(t, f"taus[{k}]") for k, t in enumerate(taus)]
    clocks = [_true_clock(s, f"true_clocks[{k}]") for k, s in enumerate(true_clocks)]
    errs = []
    for k in range(len(taus)):
        if clocks[k].shape != taus[k].shape:
            raise ValueError(f"true_clocks[{k}]: shape {clocks[k].shape}, expected "
                             f"{taus[k].shape}")
        for m in range(len(taus)):
            if m == k:
                continue
            idx = np.arange(len(taus[m]), dtype=float)
            inside = (clocks[k] >= clocks[m][0]) & (clocks[k] <= clocks[m][-1])
            true_j = np.interp(clocks[k][inside], clocks[m], idx)
            est_j = _interp_monotone(taus[k][inside], taus[m], idx)
            errs.append(np.abs(est_j - true_j))
    return float(np.mean(np.concatenate(errs)))


def _interp_monotone(v, xp, fp):
    """np.interp for a non-decreasing (possibly repeating) xp: repeated values averaged."""
    ux, inv = np.unique(xp, return_inverse=True)
    uf = np.bincount(inv, weights=fp) / np.bincount(inv)
    return np.interp(v, ux, uf)


def alignment_error_vs_plan(tau, hidden_clock, true_clock) -> float:
    """Mean alignment error (demonstration samples) of one demonstration against its truth.

    ``tau`` (N,) hidden step of each sample; ``hidden_clock`` (H,) the reference (plan) time
    of each hidden step (e.g. through a DTW of the hidden trajectory against the intended
    one); ``true_clock`` (N,) the sample's true plan time. The estimated plan time
    ``hidden_clock[tau_j]`` is converted back to a sample index of this demonstration
    through its true clock and compared with j."""
    tau = np.asarray(tau)
    true_clock = _true_clock(true_clock, "true_clock")
    hidden_clock = np.asarray(hidden_clock, float)
    if tau.shape != true_clock.shape or tau.min() < 0 or tau.max() >= len(hidden_clock):
        raise ValueError("tau: must have the shape of true_clock and index hidden_clock")
    est = hidden_clock[tau.astype(np.int64)]
    j_est = np.interp(est, true_clock, np.arange(len(tau), dtype=float))
    return float(np.mean(np.abs(j_est - np.arange(len(tau)))))
