"""Compiled per-tick numerics of :mod:`aerobat.control.actuator_monitor` (Numba).

Internal. Written by hand because the monitor's regressions are tiny (4 regressions of
at most 5 regressors, every 50 ms tick) and NumPy's per-call overhead, not arithmetic,
was their cost: over a quarter of a flight's wall time (0.11 of 0.38 s in a profiled
tic-toc flight). One call here replaces some twenty small NumPy calls per regression.

The forgetting and accumulation are the NumPy expressions element by element, in the
same order, so the regressions' sufficient statistics are bit-identical to the earlier
NumPy code's; the contrast solves with a Cholesky factor where that code inverted with
LAPACK, so θ, its standard error and R² agree to round-off (tests/control/
test_actuator_monitor.py checks them against a dense weighted least-squares fit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aerobat.control._kernels import _chol, _chol_solve


@njit(cache=True)
def ewls_step(A, b, yy, sy, w, lam, Z, y, add, G, ridge, th, se, r2):
    """One tick of ``m`` exponentially weighted regressions of ``p`` regressors.

    In place: forget the statistics A (m, p, p), b (m, p), yy, sy, w (m,) by ``lam``
    (m,); then, if ``add``, add the rows Z (m, p) with targets y (m,). Out: for the
    contrast rows G (m, p), θ = G·coef, its standard error and the fit's weighted,
    mean-removed R², each (m,), with coef = (A + ridge·I)⁻¹ b (NaN where that matrix is
    not positive definite)."""
    m, p = b.shape
    M = np.empty((p, p))
    L = np.empty((p, p))
    x = np.empty(p)
    v = np.empty(p)
    for c in range(m):
        lc = lam[c]
        for i in range(p):
            for j in range(p):
                A[c, i, j] *= lc
            b[c, i] *= lc
        yy[c] *= lc
        sy[c] *= lc
        w[c] *= lc
        if add:
            for i in range(p):
                for j in range(p):
                    A[c, i, j] += Z[c, i] * Z[c, j]
                b[c, i] += Z[c, i] * y[c]
            yy[c] += y[c] * y[c]
            sy[c] += y[c]
            w[c] += 1.0
        for i in range(p):
            for j in range(p):
                M[i, j] = A[c, i, j]
            M[i, i] += ridge
        if not _chol(M, L, p):
            th[c] = np.nan
            se[c] = np.nan
            r2[c] = np.nan
            continue
        _chol_solve(L, b[c], x, p)
        _chol_solve(L, G[c], v, p)
        cb = 0.0
        gx = 0.0
        gv = 0.0
        for i in range(p):
            cb += x[i] * b[c, i]
            gx += G[c, i] * x[i]
            gv += G[c, i] * v[i]
        sse = max(yy[c] - cb, 0.0)
        s2 = sse / max(w[c] - p, 1.0)
        th[c] = gx
        se[c] = math.sqrt(max(gv * s2, 0.0))
        sst = max(yy[c] - sy[c] * sy[c] / max(w[c], 1e-9), 1e-12)
        r2[c] = 1.0 - sse / sst


@njit(cache=True)
def slowed_errors(u, s, has, tau, rate, dt, substeps, e):
    """The slow hypothesis' servos over one control period, per channel j: from position
    ``s[j]`` (``u[j]`` where not ``has[j]``), a first-order lag ``tau[j]`` s with rate
    limit ``rate[j]`` /s toward the held stick ``u[j]`` over ``dt`` s in ``substeps``
    Euler-exact steps. In place: ``s`` the new positions, ``has`` True, ``e`` the period's
    mean position − u (the scalar :func:`~aerobat.control.actuator_monitor.
    slowed_stick_error`, step for step)."""
    h = dt / substeps
    for j in range(u.shape[0]):
        sj = s[j] if has[j] else u[j]
        a = 1.0 - math.exp(-h / tau[j])
        lim = rate[j] * h
        acc = 0.0
        for _ in range(substeps):
            step = a * (u[j] - sj)
            step = step if step > -lim else -lim  # Python's max(-lim, step)
            step = step if step < lim else lim  # min(lim, ...)
            sj += step
            acc += sj
        s[j] = sj
        has[j] = True
        e[j] = acc / substeps - u[j]
