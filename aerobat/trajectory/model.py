"""The generative model of trajectory learning (paper §4.1–4.2): options, demonstrations on
the learning grid, observed biases, and prior knowledge as extra observations.

Hidden chain (hidden step ``dt_h = 1 / (rate_hz · hidden_factor)`` s, length
``H = round(hidden_factor · mean N^k)``), error coordinates around a nominal::

    e_t = [δx_t (12: δp, δθ, δv, δω), δu_t (4), δβ_t (6), δ^0_t (3) … δ^{M−1}_t (3)]
    x_{t+1} = f(x_t, u_t; β_t) ⊞ w^x,   u_{t+1} = u_t + w^u,   β_{t+1} = β_t + w^β,
    δ^k_{t+1} = δ^k_t + w^δ                (per-demonstration position drift, m)

with f the §3 crude model (:mod:`aerobat.model.crude_dynamics`) and β the 6 acceleration
biases it takes per step (body m/s², rad/s²): f_t = f + β_t.  Demonstration k's sample j
(on the learning grid, ``rate_hz``) is observed at hidden step τ_j^k::

    y_j^k ⊟ (x_τ + [δ^k_τ; 0]) = v^x (12),   u_j^k − u_τ = v^u (4),   β_j^k − β_τ = v^β (6)

where ``β_j^k`` is the observed bias of the transition j → j+1 (:func:`observed_bias`): the
finite-difference acceleration of the demonstration minus the crude model's prediction at
sample j.  Every noise is diagonal Gaussian; the M-step learns its variances.  Prior
knowledge (:mod:`aerobat.maneuvers.priors`) adds ``0 = ρ(x_t) + v^ρ`` at the hidden steps
whose time ``t·dt_h`` lies in the annotation's window, with the annotation's std.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from aerobat.geometry import GRAVITY
from aerobat.io_utils import guarded_from_dict
from aerobat.maneuvers.priors import AltitudeBand, Annotation, FixedHeading, InPlace, VerticalPlane
from aerobat.trajectory import PRIOR_KINDS

__all__ = ["LearnOptions", "Demo", "prepare_demo", "observed_bias", "prior_blocks",
           "priors_from_kinds", "OBS_NAMES", "PROC_NAMES", "PRIOR_KINDS"]

OBS_NAMES = ("px", "py", "pz", "rx", "ry", "rz", "vx", "vy", "vz", "wx", "wy", "wz",
             "u1", "u2", "u3", "u4", "b_ax", "b_ay", "b_az", "b_wx", "b_wy", "b_wz")
"""The 22 observation components (error state, sticks, observed biases)."""
PROC_NAMES = OBS_NAMES + ("drift_x", "drift_y", "drift_z")
"""The 25 process-noise components (hidden dynamics block, then the shared drift walk)."""


def _std_tuple(v, n, name):
    a = np.asarray(v, float)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"LearnOptions.{name}: expected {n} positive numbers, got {v!r}")
    return tuple(float(c) for c in a)


@dataclasses.dataclass(frozen=True)
class LearnOptions:
    """Options of :func:`aerobat.trajectory.em.learn_trajectory` (units in the names).

    ``rate_hz``: the learning grid of the demonstrations (they are decimated to it; samples
    missing there are masked); the hidden step is ``1 / (rate_hz · hidden_factor)`` s.
    ``obs_std``/``proc_std``: initial standard deviations of the 22 observation and 22
    hidden-dynamics noises (:data:`OBS_NAMES`; the process ones per second of hidden time:
    the variance per step is ``std² · dt_h``); EM updates both (diagonal) unless
    ``learn_noise`` is False.  ``drift_std_m``: std of each drift at the start;
    ``drift_walk_mps``: its random walk, m/√s (learned if ``learn_drift``);
    ``drift_mean_std_m``: if set, the drifts of the included demonstrations average to
    zero within this std, m (off by default: with a position prior, the demonstrations'
    common drift is what the prior removes; measured worse on the flips when on).
    ``shared_drift``: one more drift, shared by all demonstrations (the same start std
    and walk as each one's own): ``y^k = x + c + δ^k``. The pilot's systematic error is
    common to his demonstrations; with only independent drifts its cost grows with their
    number M while a prior's does not, so the learned path leans towards the common
    error as M grows. With the shared drift the split between prior and drift no longer
    depends on M. The result's ``drift`` then holds each demonstration's whole drift
    (its own plus the shared one), as without it.
    ``drift_after_alignment``: align without drifts first; once the alignments have
    settled (or after ``max_iter``), keep them and run ``drift_passes`` more EM
    iterations with the drifts: a drift walk present while aligning absorbs the
    misalignment and locks it in (flips: 4.7 vs 1.0 samples of alignment error).
    ``change_tol``: the alignments have "stopped changing" when at most this fraction of
    all samples moved in the last warp (0: exactly unchanged).
    ``band_s``: half width of the time-warp band around the previous alignment, s.
    ``outlier_nats``: a demonstration whose mean negative log-likelihood per sample exceeds
    the median of the others by this much (and by 6 robust deviations) is excluded.
    """

    rate_hz: float = 20.0
    hidden_factor: float = 2.0
    max_iter: int = 30
    min_iter: int = 3
    change_tol: float = 0.001
    warmup_passes: int = 3
    band_s: float = 1.5
    d_prior_count: float = 1.0
    drift: bool = True
    drift_std_m: float = 0.5
    drift_walk_mps: float = 0.1
    drift_mean_std_m: float | None = None
    shared_drift: bool = False
    drift_after_alignment: bool = True
    drift_passes: int = 3
    learn_drift: bool = False
    learn_noise: bool = True
    demo_scales: bool = False
    obs_std: tuple = (0.5, 0.5, 0.5, 0.1, 0.1, 0.1, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5,
                      0.1, 0.1, 0.1, 0.1, 3.0, 3.0, 3.0, 5.0, 5.0, 5.0)
    proc_std: tuple = (0.01, 0.01, 0.01, 0.02, 0.02, 0.02, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0,
                       0.3, 0.3, 0.3, 0.3, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0)
    outlier_nats: float = 20.0
    init_std: tuple = (2.0, 0.3, 2.0, 2.0, 0.3, 3.0)

    def __post_init__(self) -> None:
        if self.drift_mean_std_m is None:
            pass
        elif isinstance(self.drift_mean_std_m, bool) or not (
                isinstance(self.drift_mean_std_m, int | float)
                and math.isfinite(self.drift_mean_std_m) and self.drift_mean_std_m > 0):
            raise ValueError(f"LearnOptions.drift_mean_std_m: must be None or a positive "
                             f"number, got {self.drift_mean_std_m!r}")
        for name in ("rate_hz", "hidden_factor", "band_s", "drift_std_m", "drift_walk_mps",
                     "outlier_nats"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"LearnOptions.{name}: must be a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not 1.0 <= self.hidden_factor <= 3.0:
            raise ValueError(f"LearnOptions.hidden_factor: {self.hidden_factor} must be in [1, 3]")
        for name in ("max_iter", "min_iter", "warmup_passes", "drift_passes"):
            v, lo = getattr(self, name), (1 if name == "max_iter" else 0)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"LearnOptions.{name}: must be an int >= {lo}, got {v!r}")
        if isinstance(self.change_tol, bool) or not (
                isinstance(self.change_tol, int | float) and 0 <= self.change_tol < 0.5):
            raise ValueError(f"LearnOptions.change_tol: {self.change_tol!r} must be in [0, 0.5)")
        if not (math.isfinite(self.d_prior_count) and self.d_prior_count > 0):
            raise ValueError(f"LearnOptions.d_prior_count: {self.d_prior_count} must be > 0")
        for name in ("drift", "learn_drift", "learn_noise", "drift_after_alignment",
                     "demo_scales"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"LearnOptions.{name}: must be true or false")
        object.__setattr__(self, "obs_std", _std_tuple(self.obs_std, 22, "obs_std"))
        object.__setattr__(self, "proc_std", _std_tuple(self.proc_std, 22, "proc_std"))
        object.__setattr__(self, "init_std", _std_tuple(self.init_std, 6, "init_std"))

    @property
    def dt_hidden(self) -> float:
        return 1.0 / (self.rate_hz * self.hidden_factor)

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}

    @classmethod
    @guarded_from_dict("LearnOptions")
    def from_dict(cls, d: dict) -> LearnOptions:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"options: unknown key(s) {unknown}")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


@dataclasses.dataclass(frozen=True)
class Demo:
    """One demonstration on the learning grid: ``t`` (N,) s from 0, ``x`` (N, 13),
    ``u`` (N, 4), observed biases ``b`` (N, 6) (transition j → j+1); NaN rows are masked
    (missing samples).  ``name`` labels messages."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    b: np.ndarray
    name: str = ""

    @property
    def n(self) -> int:
        return int(self.t.shape[0])


def _rotmats(q):
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def observed_bias(x: np.ndarray, u: np.ndarray, params: np.ndarray, dt: float) -> np.ndarray:
    """Observed biases β_j (N, 6) of a demonstration sampled every ``dt`` s.

    ``β_j = [R_jᵀ((v_{j+1} − v_j)/dt − g) − m(y_j); (ω_{j+1} − ω_j)/dt − ω̇(y_j)]``: what the
    crude model (``params`` (15,)) must add at sample j to reproduce the step j → j+1
    exactly in velocity and body rate (the §3 semi-implicit step).  The last row and rows
    next to a missing sample are NaN.
    """
    p = np.asarray(params, float)
    N = x.shape[0]
    out = np.full((N, 6), np.nan)
    if N < 2:
        return out
    x0, x1, u0 = x[:-1], x[1:], u[:-1]
    R = _rotmats(x0[:, 3:7])
    vb = np.einsum("tji,tj->ti", R, x0[:, 7:10])
    m = np.stack([p[0] * vb[:, 0], p[1] * vb[:, 1] + p[10],
                  p[2] * vb[:, 2] + p[9] * u0[:, 3] + p[14]], axis=1)
    acc_w = (x1[:, 7:10] - x0[:, 7:10]) / dt - np.array([0.0, 0.0, GRAVITY])
    out[:-1, 0:3] = np.einsum("tji,tj->ti", R, acc_w) - m
    wd = (x1[:, 10:13] - x0[:, 10:13]) / dt
    model_wd = np.stack([p[3 + i] * x0[:, 10 + i] + p[6 + i] * u0[:, i] + p[11 + i]
                         for i in range(3)], axis=1)
    out[:-1, 3:6] = wd - model_wd
    return out


def prepare_demo(t, x, u, rate_hz: float, params: np.ndarray, name: str = "") -> Demo:
    """Put a demonstration (``t`` (T,) s increasing, ``x`` (T, 13), ``u`` (T, 4); NaN rows
    allowed) on the uniform grid ``t[0] + j / rate_hz``: each grid point takes the sample
    within a quarter period of it, if any; otherwise it is masked (NaN), never
    interpolated."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    if t.ndim != 1 or x.shape != (t.size, 13) or u.shape != (t.size, 4):
        raise ValueError(f"{name or 'demo'}: shapes t {t.shape}, x {x.shape}, u {u.shape}; "
                         "expected (T,), (T, 13), (T, 4)")
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise ValueError(f"{name or 'demo'}: field 't': needs >= 2 strictly increasing times")
    n = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-6)) + 1
    grid = t[0] + np.arange(n) / rate_hz
    i = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    i = np.where(np.abs(t[i - 1] - grid) <= np.abs(t[i] - grid), i - 1, i)
    ok = np.abs(t[i] - grid) <= 0.25 / rate_hz
    xs = np.where(ok[:, None], x[i], np.nan)
    us = np.where(ok[:, None], u[i], np.nan)
    bad = ~np.all(np.isfinite(xs), axis=1) | ~np.all(np.isfinite(us), axis=1)
    xs[bad] = np.nan
    us[bad] = np.nan
    b = observed_bias(xs, us, params, 1.0 / rate_hz)
    return Demo(grid - grid[0], xs, us, b, name)


def prior_blocks(annotations: Sequence[Annotation], t_hidden: np.ndarray, xn: np.ndarray):
    """Information-form statistics of the prior observations at every hidden step.

    Linearised ``0 = ρ(x̄_t) + J_ρ δx + v``, ``v ~ N(0, std²)``, summed over the annotations
    active at ``t_hidden`` (H,) s: returns ``J`` (H, 12, 12), ``h`` (H, 12), ``s`` (H,),
    ``ld`` (H,) (log-determinant of the noise), ``d`` (H,) int64 (dimension).
    """
    H = xn.shape[0]
    J = np.zeros((H, 12, 12))
    h = np.zeros((H, 12))
    s = np.zeros(H)
    ld = np.zeros(H)
    d = np.zeros(H, np.int64)
    for a in annotations:
        act = a.active(t_hidden)
        if not act.any():
            continue
        xa = xn[act]
        r = a.prior.residual(xa)          # (Ta, dim)
        Jr = a.prior.jacobian(xa)         # (Ta, dim, 12)
        w = 1.0 / (a.std * a.std)
        J[act] += w * np.einsum("tki,tkj->tij", Jr, Jr)
        h[act] += -w * np.einsum("tki,tk->ti", Jr, r)
        s[act] += w * np.sum(r * r, axis=1)
        ld[act] += r.shape[1] * math.log(a.std * a.std)
        d[act] += r.shape[1]
    return J, h, s, ld, d


def _yaw(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def priors_from_kinds(kinds: Sequence[str], demos: Sequence[Demo], duration_s: float, *,
                      maneuver: str = "", altitude_margin_m: float = 1.0) -> list[Annotation]:
    """Annotations for the CLI's ``--prior`` kinds, placed from the demonstrations.

    ``in-place``: position at the mean starting position (m: the pilot starts where he
    means to and drifts later, so the median of all positions would carry the common
    drift); ``plane``: the vertical plane through the mean start whose normal is the
    least-spread horizontal direction of all positions; ``heading``: the circular mean of
    the starting headings; ``altitude``: within ``altitude_margin_m`` of the mean starting
    altitude; all over ``[0, duration_s]``.
    ``maneuver``: the library's own annotations for ``maneuver`` (e.g. the logs' maneuver
    name), placed at the mean start position and heading, their windows stretched from
    the sketch's duration to ``duration_s`` (the pilot's tempo).  Default stds of the
    priors.
    """
    allp = np.concatenate([d.x[:, 0:3] for d in demos])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    starts = []
    for d in demos:
        ok = np.where(np.all(np.isfinite(d.x), axis=1))[0]
        starts.append(d.x[ok[0]])
    starts = np.array(starts)
    yaw0 = float(np.angle(np.mean(np.exp(1j * _yaw(starts[:, 3:7])))))
    p0 = starts[:, 0:3].mean(axis=0)
    out = []
    for k in kinds:
        if k == "in-place":
            out.append(Annotation(InPlace(center=p0), 0.0, duration_s, InPlace().std,
                                  "in-place"))
        elif k == "plane":
            c = allp[:, 0:2].mean(axis=0)
            _, _, vt = np.linalg.svd(allp[:, 0:2] - c, full_matrices=False)
            nrm = np.array([vt[-1, 0], vt[-1, 1], 0.0])
            out.append(Annotation(VerticalPlane(point=(p0[0], p0[1], 0.0), normal=nrm), 0.0,
                                  duration_s, VerticalPlane().std, "plane"))
        elif k == "heading":
            out.append(Annotation(FixedHeading(yaw=yaw0), 0.0, duration_s, FixedHeading().std,
                                  "heading"))
        elif k == "altitude":
            h0 = float(-np.mean(starts[:, 2]))
            out.append(Annotation(AltitudeBand(h0 - altitude_margin_m, h0 + altitude_margin_m),
                                  0.0, duration_s, AltitudeBand().std, "altitude"))
        elif k == "maneuver":
            from aerobat import maneuvers

            if not maneuver:
                raise ValueError("--prior maneuver: the demonstrations name no maneuver")
            sk = maneuvers.get(maneuver).sketch(rate_hz=10.0, start=(p0, yaw0))
            out.extend(maneuvers.hidden_time(sk.annotations, sk.duration, duration_s))
        else:
            raise ValueError(f"prior: unknown kind {k!r}; valid: {', '.join(PRIOR_KINDS)}")
    return out
