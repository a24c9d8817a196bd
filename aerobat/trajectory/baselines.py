"""Baselines that trajectory learning must beat (NOTES §4): best single demonstration,
naive time-index average, DTW barycenter averaging (DBA).

Learning-side code (no pilot import). Inputs are :class:`Candidate` trajectories: times
``t`` (T,) s, 13-states ``x`` (T, 13), sticks ``u`` (T, 4) (built from flight logs by
:func:`from_log`). Outputs are candidates on a uniform time base of the demonstrations'
mean duration.

- :func:`time_index_mean`: every demonstration resampled to a common length L by
  normalised time; positions, velocities, rates and sticks averaged; quaternions by the
  sign-invariant eigenvector (Markley) mean of ``q qᵀ``.
- :func:`dba`: DTW barycenter averaging (Petitjean et al. 2011, via ``dtaidistance``, an
  optional dependency in the ``[bench]`` extra) on continuous features: position, the
  9 rotation-matrix entries (continuous through any number of flips, unlike a rotation
  vector), velocity, rates, each block scaled to unit pooled standard deviation. The
  rotation back from the averaged entries is the nearest rotation (SVD projection, the
  chordal L2 mean); sticks are averaged along each demonstration's final warping path to
  the barycenter. Initialised from the time-index mean.
- :func:`best_single`: the demonstration with the lowest score (the benchmark scores by
  RMS position error to the intended trajectory, i.e. an oracle choice).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from aerobat.trajectory.metrics import sign_continuous

__all__ = ["Candidate", "from_log", "best_single", "time_index_mean", "dba",
           "quat_mean", "quat_to_rotmat_batch", "rotmat_to_quat_batch"]


class Candidate(NamedTuple):
    """A trajectory: ``t`` (T,) s, ``x`` (T, 13), ``u`` (T, 4), a ``label``."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    label: str = ""


def from_log(log, label: str = "") -> Candidate:
    """Candidate from a :class:`aerobat.logs.FlightLog` (its recorded ``x`` and ``u``)."""
    return Candidate(np.asarray(log.t, float) - float(log.t[0]), np.asarray(log.x, float),
                     np.asarray(log.u, float), label)


def _check(cands: Sequence[Candidate], need: int = 1) -> list[Candidate]:
    cands = list(cands)
    if len(cands) < need:
        raise ValueError(f"demonstrations: {len(cands)} given, at least {need} needed")
    for k, c in enumerate(cands):
        T = len(c.t)
        if T < 2 or np.shape(c.x) != (T, 13) or np.shape(c.u) != (T, 4):
            raise ValueError(f"demonstrations[{k}]: shapes t {np.shape(c.t)}, x "
                             f"{np.shape(c.x)}, u {np.shape(c.u)}; expected (T,), (T, 13), "
                             "(T, 4) with T >= 2")
        if not (np.all(np.isfinite(c.x)) and np.all(np.isfinite(c.u))):
            raise ValueError(f"demonstrations[{k}]: non-finite states or sticks")
    return cands


def best_single(cands: Sequence[Candidate],
                score: Callable[[Candidate], float]) -> tuple[Candidate, int, list[float]]:
    """The candidate with the lowest ``score``; returns (candidate, index, all scores)."""
    cands = _check(cands)
    s = [float(score(c)) for c in cands]
    k = int(np.argmin(s))
    return cands[k], k, s


def quat_mean(Q: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Sign-invariant mean of unit quaternions: Q (..., K, 4) → (..., 4), the principal
    eigenvector of ``Σ w_k q_k q_kᵀ`` (Markley et al. 2007), unit norm."""
    Q = np.asarray(Q, float)
    w = np.ones(Q.shape[-2]) if w is None else np.asarray(w, float)
    A = np.einsum("...ki,...kj,k->...ij", Q, Q, w)
    _, vecs = np.linalg.eigh(A)
    return vecs[..., :, -1]


def quat_to_rotmat_batch(q: np.ndarray) -> np.ndarray:
    """(T, 4) unit quaternions → (T, 3, 3) rotation matrices (body→world)."""
    w, x, y, z = np.asarray(q, float).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def rotmat_to_quat_batch(R: np.ndarray) -> np.ndarray:
    """(T, 3, 3) matrices → (T, 4) unit quaternions of their nearest rotations (SVD
    projection onto SO(3), then the sign-invariant quaternion fit of Bar-Itzhack)."""
    R = np.asarray(R, float)
    U, _, Vt = np.linalg.svd(R)
    D = np.ones(R.shape[:-1])
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    Rn = (U * D[:, None, :]) @ Vt
    # K matrix whose principal eigenvector is the quaternion of Rn
    m = Rn
    K = np.empty((len(R), 4, 4))
    K[:, 0, 0] = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    K[:, 1, 1] = m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2]
    K[:, 2, 2] = -m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2]
    K[:, 3, 3] = -m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2]
    K[:, 0, 1] = K[:, 1, 0] = m[:, 2, 1] - m[:, 1, 2]
    K[:, 0, 2] = K[:, 2, 0] = m[:, 0, 2] - m[:, 2, 0]
    K[:, 0, 3] = K[:, 3, 0] = m[:, 1, 0] - m[:, 0, 1]
    K[:, 1, 2] = K[:, 2, 1] = m[:, 0, 1] + m[:, 1, 0]
    K[:, 1, 3] = K[:, 3, 1] = m[:, 0, 2] + m[:, 2, 0]
    K[:, 2, 3] = K[:, 3, 2] = m[:, 1, 2] + m[:, 2, 1]
    _, vecs = np.linalg.eigh(K)
    q = sign_continuous(vecs[:, :, -1])
    return -q if q[0, 0] < 0 else q


def _common_length(cands, length):
    L = int(round(np.mean([len(c.t) for c in cands]))) if length is None else int(length)
    if L < 2:
        raise ValueError(f"length: {length} must be >= 2")
    return L


def _resample_normalised(c: Candidate, L: int):
    """Candidate resampled at L points of normalised time [0, 1] (states and sticks)."""
    s = (c.t - c.t[0]) / (c.t[-1] - c.t[0])
    sn = np.linspace(0.0, 1.0, L)
    xc = np.array(c.x, float)
    xc[:, 3:7] = sign_continuous(xc[:, 3:7])
    x = np.stack([np.interp(sn, s, xc[:, i]) for i in range(13)], axis=1)
    x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    u = np.stack([np.interp(sn, s, c.u[:, i]) for i in range(4)], axis=1)
    return x, u


def time_index_mean(cands: Sequence[Candidate], length: int | None = None) -> Candidate:
    """Naive average: all candidates on L (default: the mean length) points of normalised
    time, averaged sample by sample (quaternions by :func:`quat_mean`); time base
    ``k · dt`` with dt = mean duration / (L - 1)."""
    cands = _check(cands)
    L = _common_length(cands, length)
    xs, us = zip(*[_resample_normalised(c, L) for c in cands], strict=True)
    X = np.stack(xs)  # (K, L, 13)
    x = X.mean(axis=0)
    x[:, 3:7] = sign_continuous(quat_mean(np.transpose(X[:, :, 3:7], (1, 0, 2))))
    u = np.mean(np.stack(us), axis=0)
    dur = float(np.mean([c.t[-1] - c.t[0] for c in cands]))
    return Candidate(np.linspace(0.0, dur, L), x, u, "time-index mean")


def _feature_scales(cands):
    X = np.concatenate([c.x for c in cands])
    R = quat_to_rotmat_batch(X[:, 3:7]).reshape(-1, 9)

    def sd(a):
        return max(float(np.sqrt(np.mean(np.sum((a - a.mean(0)) ** 2, axis=1)))), 1e-6)

    return np.array([sd(X[:, 0:3]), sd(R), sd(X[:, 7:10]), sd(X[:, 10:13])])


def _to_features(x, scales):
    R = quat_to_rotmat_batch(x[:, 3:7]).reshape(-1, 9)
    return np.ascontiguousarray(np.hstack([x[:, 0:3] / scales[0], R / scales[1],
                                           x[:, 7:10] / scales[2], x[:, 10:13] / scales[3]]))


def _from_features(f, scales):
    x = np.empty((len(f), 13))
    x[:, 0:3] = f[:, 0:3] * scales[0]
    x[:, 3:7] = rotmat_to_quat_batch(f[:, 3:12].reshape(-1, 3, 3) * scales[1])
    x[:, 7:10] = f[:, 12:15] * scales[2]
    x[:, 10:13] = f[:, 15:18] * scales[3]
    return x


def _dtaidistance():
    try:
        from dtaidistance import dtw_barycenter, dtw_ndim
    except ImportError as e:  # optional dependency
        raise ImportError("dba: needs the optional package dtaidistance (pip install "
                          "'dtaidistance>=2.3', or the aerobat[bench] extra)") from e
    return dtw_barycenter, dtw_ndim


def dba(cands: Sequence[Candidate], *, max_it: int = 10, window: int | None = None,
        length: int | None = None, use_c: bool = True) -> Candidate:
    """DTW barycenter average of the candidates (module docstring).

    Args:
        max_it: DBA iterations (dtaidistance ``dba_loop``; stops earlier on convergence).
        window: Sakoe–Chiba half-width in samples; default None = unconstrained DTW (the
            original DBA).  dtaidistance 2.5.1's C DBA corrupts the heap (``free(): invalid
            next size``, an abort, not an exception) when a window is given and a series is
            longer than the barycenter (e.g. the loop's 161–180-sample demos, barycenter 171,
            window 54); equal lengths or no window run clean.  So an explicit window with
            ``use_c`` and series of unequal lengths is a ValueError.
        length: barycenter length (default: the mean length).
        use_c: use dtaidistance's C implementation.
    """
    cands = _check(cands)
    dtw_barycenter, dtw_ndim = _dtaidistance()
    L = _common_length(cands, length)
    scales = _feature_scales(cands)
    feats = [_to_features(c.x, scales) for c in cands]
    init = _to_features(time_index_mean(cands, L).x, scales)
    w = None
    if window is not None:
        if use_c and any(len(f) != L for f in feats):
            raise ValueError("dba: window with series of unequal lengths crashes dtaidistance's "
                             "C DBA (heap corruption); use window=None or use_c=False")
        # dtaidistance's window is absolute |i - j|: widen by the length differences
        w = int(window) + max(abs(len(f) - L) for f in feats)
    bary = dtw_barycenter.dba_loop(feats, c=init, max_it=int(max_it), use_c=use_c, window=w)
    bary = np.asarray(bary, float)
    x = _from_features(bary, scales)
    # sticks (and a count check) along each demonstration's final warping path
    usum = np.zeros((L, 4))
    n = np.zeros(L)
    for f, c in zip(feats, cands, strict=True):
        path = np.asarray(dtw_ndim.warping_path(bary, f, window=w, use_c=use_c), np.int64)
        np.add.at(usum, path[:, 0], c.u[path[:, 1]])
        np.add.at(n, path[:, 0], 1.0)
    u = usum / np.maximum(n, 1.0)[:, None]
    dur = float(np.mean([c.t[-1] - c.t[0] for c in cands]))
    return Candidate(np.linspace(0.0, dur, L), x, u, "DBA")
