"""Time warping of a demonstration against the hidden trajectory (paper §4.3, NOTES §4).

Demonstration sample ``j`` (0..N-1) is aligned to hidden step ``tau[j]`` (0..H-1) with
``tau[0] = 0`` and steps ``tau[j] - tau[j-1]`` in {1, 2, 3}, taken with probabilities
``d = (d_1, d_2, d_3)``. Given ``c(j, t)``, the negative log-likelihood of sample ``j`` at
hidden step ``t``, the most likely alignment solves

    V(0, 0) = c(0, 0),   V(0, t > 0) = inf,
    V(j, t) = c(j, t) + min_{s in {1,2,3}} [V(j-1, t-s) - log d_s],

ends at ``argmin_t V(N-1, t)`` and is read back through the stored steps.

Two entry points:

- :func:`viterbi_warp_banded` takes the costs only inside a band: row ``j`` of ``cost_band``
  (N, W) holds hidden steps ``band_lo[j] .. band_lo[j] + W - 1``; ``+inf`` marks cells outside
  the row's band (or beyond H). Memory is O(N·W): float64 costs (the caller's) plus int8
  back-pointers; no N×H array is created. This is what EM calls on long demonstrations.
- :func:`viterbi_warp` takes a full (N, H) cost and an optional ``band`` (N, 2) of
  half-open ``[lo, hi)`` ranges; it gathers the band and calls the banded kernel.

:func:`band_around` builds bands (around a previous alignment, or a diagonal one to start),
:func:`d_from_tau` the closed-form step probabilities. :func:`dtw_path` is a plain
symmetric DTW (steps (1,0), (0,1), (1,1), optional Sakoe–Chiba window) for evaluation.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "WarpResult",
    "viterbi_warp",
    "viterbi_warp_banded",
    "d_from_tau",
    "band_around",
    "dtw_path",
]


class WarpResult(NamedTuple):
    """Most likely alignment of one demonstration.

    tau: (N,) int64 hidden step of every demonstration sample; ``tau[0] = 0``, steps in {1,2,3}.
    neg_log_lik: sum_j c(j, tau_j) - sum_j log d_{tau_j - tau_{j-1}} (nats).
    """

    tau: np.ndarray
    neg_log_lik: float


@njit(cache=True)
def _viterbi_banded_kernel(cost_band, neg_log_d, lo):
    """Banded Viterbi (module docstring). Returns (tau, total, status): 0 ok, 1 infeasible,
    2 a NaN or -inf cost."""
    N, W = cost_band.shape
    inf = np.inf
    back = np.zeros((N, W), np.int8)
    prev = np.full(W, inf)
    cur = np.full(W, inf)
    tau = np.zeros(N, np.int64)
    w0 = -lo[0]
    for j in range(N):
        for w in range(W):
            c = cost_band[j, w]
            if c != c or c == -inf:
                return tau, inf, 2
    if w0 < 0 or w0 >= W:
        return tau, inf, 1
    prev[w0] = cost_band[0, w0]
    for j in range(1, N):
        shift = lo[j] - lo[j - 1]
        for w in range(W):
            c = cost_band[j, w]
            best = inf
            bs = 0
            if c < inf:
                for s in range(1, 4):
                    wp = w + shift - s
                    if wp >= 0 and wp < W:
                        v = prev[wp] + neg_log_d[s - 1]
                        if v < best:
                            best = v
                            bs = s
            if bs > 0 and best < inf:
                cur[w] = best + c
                back[j, w] = bs
            else:
                cur[w] = inf
                back[j, w] = 0
        tmp = prev
        prev = cur
        cur = tmp
    wbest = -1
    total = inf
    for w in range(W):
        if prev[w] < total:
            total = prev[w]
            wbest = w
    if wbest < 0:
        return tau, inf, 1
    tau[N - 1] = lo[N - 1] + wbest
    w = wbest
    for j in range(N - 1, 0, -1):
        s = back[j, w]
        tau[j - 1] = tau[j] - s
        w = tau[j - 1] - lo[j - 1]
    return tau, total, 0


def _neg_log_d(log_d) -> np.ndarray:
    log_d = np.asarray(log_d, dtype=np.float64)
    if log_d.shape != (3,):
        raise ValueError(f"log_d: shape {log_d.shape}, expected (3,)")
    if np.any(np.isnan(log_d)) or np.any(log_d > 1e-12) or np.all(np.isneginf(log_d)):
        raise ValueError(f"log_d: {log_d.tolist()} must be log-probabilities <= 0, not all -inf")
    return np.ascontiguousarray(-log_d)


def viterbi_warp_banded(cost_band, log_d, band_lo) -> WarpResult:
    """Most likely alignment from band-only costs.

    Args:
        cost_band: (N, W) float64; ``cost_band[j, w]`` = c(j, band_lo[j] + w), negative
            log-likelihood of demonstration sample j at that hidden step; ``+inf`` outside the
            allowed range of row j. No NaN or -inf.
        log_d: (3,) log-probabilities of hidden steps 1, 2, 3 (``-inf`` forbids a step).
        band_lo: (N,) int64 first hidden step of each row; ``band_lo[0] <= 0 < band_lo[0] + W``
            is required since ``tau[0] = 0``.

    Returns:
        WarpResult(tau (N,) int64, neg_log_lik float).

    Raises:
        ValueError: bad shapes/values, or no path with steps in {1,2,3} fits in the band.
    """
    cost_band = np.ascontiguousarray(cost_band, dtype=np.float64)
    if cost_band.ndim != 2 or cost_band.shape[0] < 1 or cost_band.shape[1] < 1:
        raise ValueError(f"cost_band: shape {cost_band.shape}, expected (N, W) with N, W >= 1")
    N, W = cost_band.shape
    lo = np.ascontiguousarray(band_lo, dtype=np.int64)
    if lo.shape != (N,):
        raise ValueError(f"band_lo: shape {lo.shape}, expected ({N},)")
    nld = _neg_log_d(log_d)
    if not (lo[0] <= 0 < lo[0] + W):
        raise ValueError("band: row 0 must allow hidden step 0 (tau[0] = 0)")
    tau, total, status = _viterbi_banded_kernel(cost_band, nld, lo)
    if status == 2:
        raise ValueError("cost_band: NaN or -inf cost (use +inf for forbidden cells)")
    if status != 0:
        raise ValueError(
            f"band: infeasible, no alignment of {N} samples with steps in {{1,2,3}} "
            f"(allowed by log_d) stays inside the band with finite cost; widen the band")
    return WarpResult(tau, float(total))


def viterbi_warp(cost, log_d, band=None) -> WarpResult:
    """Most likely alignment from a full cost matrix (thin wrapper of the banded kernel).

    Args:
        cost: (N, H) float64 negative log-likelihood of sample j at hidden step t (+inf allowed).
        log_d: (3,) log-probabilities of steps 1, 2, 3.
        band: (N, 2) int64 half-open ``[lo, hi)`` allowed hidden range per row, or None (all).

    Returns:
        WarpResult(tau (N,) int64, neg_log_lik float).
    """
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2:
        raise ValueError(f"cost: shape {cost.shape}, expected (N, H)")
    N, H = cost.shape
    if band is None:
        return viterbi_warp_banded(cost, log_d, np.zeros(N, np.int64))
    band = _check_band(band, N, H)
    lo, hi = band[:, 0], band[:, 1]
    W = int(np.max(hi - lo))
    cols = lo[:, None] + np.arange(W)[None, :]
    inside = cols < hi[:, None]
    cost_band = np.full((N, W), np.inf)
    rows = np.broadcast_to(np.arange(N)[:, None], cols.shape)
    cost_band[inside] = cost[rows[inside], cols[inside]]
    return viterbi_warp_banded(cost_band, log_d, lo)


def _check_band(band, N: int, H: int) -> np.ndarray:
    band = np.asarray(band)
    if band.shape != (N, 2):
        raise ValueError(f"band: shape {band.shape}, expected ({N}, 2)")
    if not np.issubdtype(band.dtype, np.integer):
        raise ValueError(f"band: dtype {band.dtype}, expected integers")
    band = band.astype(np.int64)
    if np.any(band[:, 0] < 0) or np.any(band[:, 1] > H) or np.any(band[:, 1] <= band[:, 0]):
        raise ValueError(f"band: every row needs 0 <= lo < hi <= H = {H}")
    return band


def d_from_tau(tau, prior_count: float = 1.0) -> np.ndarray:
    """Closed-form step probabilities: ``d_s = (#steps of size s + prior) / (N - 1 + 3 prior)``.

    Args:
        tau: (N,) integer alignment with steps in {1, 2, 3}.
        prior_count: pseudo-count added to each of the three steps (>= 0; > 0 if N = 1).

    Returns:
        (3,) float64 probabilities of steps 1, 2, 3 (sum 1).
    """
    tau = np.asarray(tau)
    if tau.ndim != 1 or tau.size < 1 or not np.issubdtype(tau.dtype, np.integer):
        raise ValueError(f"tau: shape {tau.shape} dtype {tau.dtype}, expected (N,) integers")
    steps = np.diff(tau)
    if np.any((steps < 1) | (steps > 3)):
        raise ValueError("tau: steps must be in {1, 2, 3}")
    a = float(prior_count)
    if not np.isfinite(a) or a < 0 or (a == 0 and steps.size == 0):
        raise ValueError(f"prior_count: {prior_count!r} must be >= 0 (> 0 for a single sample)")
    counts = np.bincount(steps - 1, minlength=3).astype(np.float64) + a
    return counts / counts.sum()


def band_around(tau_prev, H: int, half_width: int, n: int | None = None) -> np.ndarray:
    """Allowed hidden ranges ``[lo, hi)`` (N, 2) int64 for banded time warping.

    Args:
        tau_prev: (N,) previous alignment (integers, non-decreasing, ``tau_prev[0] = 0``), or
            None for the diagonal initial band ``round(j · min(3, (H-1)/(N-1)))``, which is a
            feasible alignment itself (then ``n`` = N is required).
        H: hidden trajectory length (>= N).
        half_width: allowed deviation (hidden steps) on each side, >= 0.
        n: number of samples when ``tau_prev`` is None.

    The band is also clipped to the reachable cone ``j <= t <= 3 j`` and to [0, H); row 0 is
    always {0}. A band around a feasible alignment is feasible.
    """
    H = int(H)
    hw = int(half_width)
    if hw < 0:
        raise ValueError(f"half_width: {half_width} must be >= 0")
    if tau_prev is None:
        if n is None or int(n) < 1:
            raise ValueError("n: the number of samples (>= 1) is required when tau_prev is None")
        N = int(n)
        if H < N:
            raise ValueError(f"H: {H} hidden steps cannot hold {N} samples (steps >= 1)")
        slope = min(3.0, (H - 1) / (N - 1)) if N > 1 else 0.0
        center = np.rint(np.arange(N) * slope).astype(np.int64)
    else:
        center = np.asarray(tau_prev)
        if center.ndim != 1 or center.size < 1 or not np.issubdtype(center.dtype, np.integer):
            raise ValueError(f"tau_prev: shape {center.shape}, expected (N,) integers")
        center = center.astype(np.int64)
        N = center.size
        if center[0] != 0 or np.any(np.diff(center) < 0) or center[-1] >= H:
            raise ValueError(f"tau_prev: must start at 0, be non-decreasing and stay below H={H}")
    j = np.arange(N, dtype=np.int64)
    lo = np.maximum(np.maximum(center - hw, j), 0)
    hi = np.minimum(np.minimum(center + hw + 1, 3 * j + 1), H)
    if np.any(hi <= lo):
        raise ValueError(f"band: empty rows (H={H} too short for {N} samples?)")
    return np.stack([lo, hi], axis=1)


@njit(cache=True)
def _dtw_banded_kernel(a, b, window):
    """Symmetric DTW of a (N, d) and b (M, d), squared Euclidean local cost computed on the
    fly, cells ``|j - i·(M-1)/(N-1)| <= window`` only: O(N·W) int8 back-pointers and two
    rows of cumulative cost (W = the band width). Returns (path (K, 2), total)."""
    N, M = a.shape[0], b.shape[0]
    d = a.shape[1]
    inf = np.inf
    ratio = (M - 1) / (N - 1) if N > 1 else 0.0
    lo = np.empty(N, np.int64)
    hi = np.empty(N, np.int64)
    W = 1
    for i in range(N):
        c = i * ratio
        lo[i] = max(0, int(np.ceil(c - window - 1e-9)))
        hi[i] = min(M - 1, int(np.floor(c + window + 1e-9)))
        if i == N - 1:
            hi[i] = M - 1
        if i == 0:
            lo[i] = 0
        W = max(W, hi[i] - lo[i] + 1)
    back = np.zeros((N, W), np.int8)  # 0 diagonal, 1 from (i-1, j), 2 from (i, j-1)
    prev = np.full(W, inf)
    cur = np.full(W, inf)
    for i in range(N):
        for w in range(W):
            cur[w] = inf
        for j in range(lo[i], hi[i] + 1):
            dist = 0.0
            for k in range(d):
                r = a[i, k] - b[j, k]
                dist += r * r
            if i == 0 and j == 0:
                cur[0] = dist
                continue
            best = inf
            arg = 0
            if i > 0 and lo[i - 1] <= j - 1 <= hi[i - 1] and prev[j - 1 - lo[i - 1]] < best:
                best = prev[j - 1 - lo[i - 1]]
                arg = 0
            if i > 0 and lo[i - 1] <= j <= hi[i - 1] and prev[j - lo[i - 1]] < best:
                best = prev[j - lo[i - 1]]
                arg = 1
            if j - 1 >= lo[i] and cur[j - 1 - lo[i]] < best:
                best = cur[j - 1 - lo[i]]
                arg = 2
            cur[j - lo[i]] = dist + best
            back[i, j - lo[i]] = arg
        tmp = prev
        prev = cur
        cur = tmp
    total = prev[M - 1 - lo[N - 1]]
    path = np.empty((N + M, 2), np.int64)
    if not total < inf:
        return path[:0], inf
    i = N - 1
    j = M - 1
    k = 0
    while True:
        path[k, 0] = i
        path[k, 1] = j
        k += 1
        if i == 0 and j == 0:
            break
        arg = back[i, j - lo[i]]
        if arg == 0:
            i -= 1
            j -= 1
        elif arg == 1:
            i -= 1
        else:
            j -= 1
    return path[:k][::-1].copy(), total


def dtw_path(a, b, window: float | None = None):
    """Plain symmetric DTW between sequences a (N, d) and b (M, d), squared Euclidean cost.

    Args:
        window: Sakoe–Chiba half-width in samples of b around the diagonal
            ``j = i·(M-1)/(N-1)`` (None: unconstrained; widened to at least
            ``(M-1)/(N-1) + 1`` so a path exists).

    Returns:
        (path (K, 2) int64 index pairs from (0, 0) to (N-1, M-1), total cost float).
        Memory O(N·W) (int8 back-pointers), no N×M matrix.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if b.ndim == 1:
        b = b[:, None]
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or len(a) < 1 or len(b) < 1:
        raise ValueError(f"dtw_path: shapes {a.shape} and {b.shape}, expected (N, d) and (M, d)")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("dtw_path: non-finite values in the sequences")
    N, M = len(a), len(b)
    slope = (M - 1) / (N - 1) if N > 1 else float(M)
    w = float(M) if window is None else float(window)
    if not w >= 0:
        raise ValueError(f"dtw_path: window {window} must be >= 0")
    w = min(max(w, slope + 1.0), float(M))
    path, total = _dtw_banded_kernel(np.ascontiguousarray(a), np.ascontiguousarray(b), w)
    return path, float(total)
