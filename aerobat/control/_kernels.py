"""Compiled iLQR/box-DDP kernels (Numba). Internal; use :mod:`aerobat.control.ilqr`.

The dynamics and the state manifold are the module globals ``_step, _jac,
_hess, _diff, _ddiff`` (njit functions writing into preallocated outputs):

* ``_step(x, u, t, p, tv, out)``: next state (nx,) of state ``x`` (nx,) under ``u``
  (nu,) at step ``t``; ``p`` (np,) float parameters, ``tv`` (rows, ntv)
  time-varying data (e.g. the bias β_t of f_t = f + β_t);
* ``_jac(x, u, t, p, tv, A, B)``: error-state Jacobians A (ndx, ndx), B (ndx, nu);
* ``_hess(x, u, t, p, tv, lam, Hxx, Hux, Huu)``: ADD ``Σ_i lam_i ∇²f_i`` (error
  coordinates) into the leading blocks of Hxx (ndx, ndx), Hux (nu, ndx), Huu
  (only called with the full second-order option);
* ``_diff(xref, x, p, e)``: e = x ⊟ xref (ndx,); ``_ddiff(xref, x, p, J)``:
  J = ∂((x ⊞ δ) ⊟ xref)/∂δ at δ = 0 (ndx, ndx).

Why globals, not function arguments: Numba can pass dispatchers as arguments,
but measured here that costs ~14 µs per call and defeats the on-disk cache
("dynamic globals"). Bound statically, the built-in models (linear, pendulum,
crude helicopter; :mod:`aerobat.control.systems`) compile once into the cache
and a solve costs a few µs of dispatch. A user model gets its own copy of this
module's kernels with its functions bound (:func:`make_core`; compiled per
process, not cached).
"""

from __future__ import annotations

import inspect
import math
import sys

import numpy as np
from numba import njit

from aerobat.control.systems import builtin_ddiff as _ddiff
from aerobat.control.systems import builtin_diff as _diff
from aerobat.control.systems import builtin_hess as _hess
from aerobat.control.systems import builtin_jac as _jac
from aerobat.control.systems import builtin_step as _step

_FM = {"arcp", "nsz"}
"""Fast-math flags: without nnan/ninf (the non-finite checks must survive) and without
reassoc/contract. With those two, a kernel compiled in this process and the same kernel
loaded from Numba's cache gave results differing in the last bits (a hover flight's RMS
error 0.3712326514482084 vs ...089), so a flight's metrics depended on whether its
process had compiled the code or found it cached: a resumed campaign or a worker process
would not reproduce an uninterrupted run bit for bit. Without them both agree; the flips'
median tick time moved within noise (0.32-0.36 vs 0.34-0.37 ms, alternating runs)."""

# option vector layout (float64)
O_MAX_ITER = 0
O_TOL_DECREMENT = 1
O_TOL_COST = 2
O_MU0 = 3
O_MU_MIN = 4
O_MU_MAX = 5
O_MU_INC = 6
O_MU_DEC = 7
O_C1 = 8
O_LS_BETA = 9
O_LS_MIN_ALPHA = 10
O_SECOND_ORDER = 11
O_USE_BOX = 12
O_USE_DU = 13
O_MIN_ITER = 14
N_OPTS = 15

# reason codes
R_MAX_ITER = 0
R_CONVERGED_DECREMENT = 1
R_CONVERGED_COST = 2
R_LINE_SEARCH_FAILED = 3
R_REGULARISATION_LIMIT = 4
R_NONFINITE_INITIAL = 5

# info vector layout
I_ITERATIONS = 0
I_REASON = 1
I_COST = 2
I_MU = 3
I_N_HIST = 4
I_LAST_ALPHA = 5
I_DECREMENT = 6
N_INFO = 7


@njit(cache=True)
def _chol(A, L, n):
    """Cholesky A = L Lᵀ of the leading n×n block; False if not positive definite."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0):
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _chol_solve(L, b, x, n):
    """Solve L Lᵀ x = b (leading n block)."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@njit(cache=True)
def _qp_value(H, g, x, m):
    v = 0.0
    for i in range(m):
        hx = 0.0
        for j in range(m):
            hx += H[i, j] * x[j]
        v += x[i] * (g[i] + 0.5 * hx)
    return v


@njit(cache=True)
def box_qp(H, g, lo, hi, x, free, m, maxiter=100):
    """Projected-Newton box QP of Tassa, Mansard & Todorov (ICRA 2014).

    min ½ xᵀHx + gᵀx  s.t. lo ≤ x ≤ hi, H (m, m) positive definite; ``x`` (m,)
    is the warm start on entry and the solution on exit; ``free`` (m,) is set
    to 1 for the free and 0 for the clamped coordinates. Returns False if the
    free block of H is not positive definite.
    """
    Hf = np.empty((m, m))
    Lf = np.empty((m, m))
    bf = np.empty(m)
    sf = np.empty(m)
    grad = np.empty(m)
    d = np.empty(m)
    xc = np.empty(m)
    idx = np.empty(m, dtype=np.int64)
    for i in range(m):
        x[i] = min(hi[i], max(lo[i], x[i]))
    val = _qp_value(H, g, x, m)
    for _ in range(maxiter):
        for i in range(m):
            s = g[i]
            for j in range(m):
                s += H[i, j] * x[j]
            grad[i] = s
        nf = 0
        gn = 0.0
        for i in range(m):
            clamped = (x[i] <= lo[i] and grad[i] > 0.0) or (x[i] >= hi[i] and grad[i] < 0.0)
            free[i] = 0 if clamped else 1
            if not clamped:
                idx[nf] = i
                nf += 1
                gn += grad[i] * grad[i]
        if nf == 0 or gn < 1e-26:
            break
        for a in range(nf):
            for b in range(nf):
                Hf[a, b] = H[idx[a], idx[b]]
        if not _chol(Hf, Lf, nf):
            return False
        # Newton step on the free set (clamped coordinates fixed)
        for a in range(nf):
            bf[a] = grad[idx[a]]
        _chol_solve(Lf, bf, sf, nf)
        for i in range(m):
            d[i] = 0.0
        sdotg = 0.0
        for a in range(nf):
            d[idx[a]] = -sf[a]
            sdotg -= sf[a] * bf[a]
        if sdotg >= -1e-30:
            break
        step = 1.0
        accepted = False
        nval = val
        while step > 1e-12:
            for i in range(m):
                xc[i] = min(hi[i], max(lo[i], x[i] + step * d[i]))
            nval = _qp_value(H, g, xc, m)
            if (nval - val) <= 0.1 * step * sdotg:
                accepted = True
                break
            step *= 0.6
        if not accepted:
            break
        for i in range(m):
            x[i] = xc[i]
        if val - nval < 1e-14 * (1.0 + abs(val)):
            val = nval
            break
        val = nval
    # final active set at the solution
    for i in range(m):
        s = g[i]
        for j in range(m):
            s += H[i, j] * x[j]
        clamped = (x[i] <= lo[i] and s > 0.0) or (x[i] >= hi[i] and s < 0.0)
        free[i] = 0 if clamped else 1
    return True


@njit(cache=True, inline="always")
def _stage_cost(e, uo, t, u_prev0, uref, wx, wu, wdu, rdu, ndx, nu, use_du):
    """Stage cost at step t of controls ``uo`` (T, nu) (index-based: no array views)."""
    c = 0.0
    for i in range(ndx):
        c += wx[t, i] * e[i] * e[i]
    for i in range(nu):
        d = uo[t, i] - uref[t, i]
        c += wu[t, i] * d * d
        if use_du:
            d = uo[t, i] - (u_prev0[i] if t == 0 else uo[t - 1, i]) - rdu[t, i]
            c += wdu[t, i] * d * d
    return 0.5 * c


@njit(cache=True, inline="always")
def _fwd(ndx, nu, na, alpha, Kg, kf, xnom, unom, xo, uo, x0, p, tv, xref, uref, wx, wu, wdu, rdu,
         u_prev0, lb, ub, use_box, use_du, e, dxv):
    T = unom.shape[0]
    nx = x0.shape[0]
    n = ndx + na
    cost = 0.0
    xo[0, :] = x0
    for t in range(T):
        _diff(xnom[t], xo[t], p, e)
        for i in range(ndx):
            dxv[i] = e[i]
        for i in range(na):
            dxv[ndx + i] = 0.0 if t == 0 else uo[t - 1, i] - unom[t - 1, i]
        for i in range(nu):
            s = unom[t, i] + alpha * kf[t, i]
            for j in range(n):
                s += Kg[t, i, j] * dxv[j]
            if use_box:
                s = min(ub[t, i], max(lb[t, i], s))
            uo[t, i] = s
        _diff(xref[t], xo[t], p, e)
        cost += _stage_cost(e, uo, t, u_prev0, uref, wx, wu, wdu, rdu, ndx, nu, use_du)
        _step(xo[t], uo[t], t, p, tv, xo[t + 1])
        if not math.isfinite(cost):
            return np.inf
    _diff(xref[T], xo[T], p, e)
    ct = 0.0
    for i in range(ndx):
        ct += wx[T, i] * e[i] * e[i]
    cost += 0.5 * ct
    for i in range(nx):
        if not math.isfinite(xo[T, i]):
            return np.inf
    return cost


@njit(cache=True)
def _forward(alpha, Kg, kf, xnom, unom, xo, uo, x0, p, tv, xref, uref, wx, wu, wdu, rdu,
             u_prev0, lb, ub, use_box, use_du, e, dxv):
    """Closed-loop rollout u = ū + αk + K (x ⊟ x̄, u_prev − ū_prev) from x0; returns the cost
    (constant sizes for the 12-state/4-stick/Δu case)."""
    nu = unom.shape[1]
    ndx = wx.shape[1]
    if ndx == 12 and nu == 4 and use_du:
        return _fwd(12, 4, 4, alpha, Kg, kf, xnom, unom, xo, uo, x0, p, tv, xref, uref, wx, wu,
                    wdu, rdu, u_prev0, lb, ub, use_box, True, e, dxv)
    return _fwd(ndx, nu, nu if use_du else 0, alpha, Kg, kf, xnom, unom, xo, uo, x0, p, tv, xref,
                uref, wx, wu, wdu, rdu, u_prev0, lb, ub, use_box, use_du, e, dxv)


@njit(cache=True, fastmath=_FM, inline="always")
def _der(ndx, nu, na, xs, us, p, tv, xref, uref, wx, wu, wdu, rdu, u_prev0, use_du, Af, Bf, lx, lxx,
         lu):
    T = us.shape[0]
    e = np.empty(ndx)
    J = np.empty((ndx, ndx))
    We = np.empty(ndx)
    for t in range(T + 1):
        _diff(xref[t], xs[t], p, e)
        _ddiff(xref[t], xs[t], p, J)
        for i in range(ndx):
            We[i] = wx[t, i] * e[i]
        # lx = Jᵀ W e ; lxx = Jᵀ W J (rows of J are sparse: skip zeros)
        for j in range(ndx):
            lx[t, j] = 0.0
            for b in range(ndx):
                lxx[t, j, b] = 0.0
        for i in range(ndx):
            wi = wx[t, i]
            for a in range(ndx):
                ja = J[i, a]
                if ja != 0.0:
                    lx[t, a] += ja * We[i]
                    c = ja * wi
                    if c != 0.0:
                        for b in range(ndx):
                            lxx[t, a, b] += c * J[i, b]
        if t < T:
            for i in range(nu):
                up = u_prev0[i] if t == 0 else us[t - 1, i]
                lu[t, i] = wu[t, i] * (us[t, i] - uref[t, i])
                if use_du:
                    d = us[t, i] - up - rdu[t, i]
                    lu[t, i] += wdu[t, i] * d
                    lx[t, ndx + i] = -wdu[t, i] * d
            _jac(xs[t], us[t], t, p, tv, Af[t], Bf[t])
        else:
            for i in range(na):
                lx[t, ndx + i] = 0.0


@njit(cache=True, fastmath=_FM)
def _derivatives(xs, us, p, tv, xref, uref, wx, wu, wdu, rdu, u_prev0, use_du, Af, Bf, lx, lxx, lu):
    """Cost gradient/Gauss-Newton Hessian and dynamics Jacobians along (xs, us)
    (constant sizes for the 12-state/4-stick/Δu case)."""
    nu = us.shape[1]
    ndx = wx.shape[1]
    if ndx == 12 and nu == 4 and use_du:
        _der(12, 4, 4, xs, us, p, tv, xref, uref, wx, wu, wdu, rdu, u_prev0, True, Af, Bf, lx,
             lxx, lu)
    else:
        _der(ndx, nu, nu if use_du else 0, xs, us, p, tv, xref, uref, wx, wu, wdu, rdu, u_prev0,
             use_du, Af, Bf, lx, lxx, lu)


@njit(cache=True, fastmath=_FM)
def _chol_inv(L, Linv, Qinv, n):
    """Qinv = (L Lᵀ)⁻¹ (leading n block) from the Cholesky factor L; Linv is scratch."""
    for j in range(n):
        Linv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Linv[k, j]
            Linv[i, j] = s / L[i, i]
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(j, n):
                s += Linv[k, i] * Linv[k, j]
            Qinv[i, j] = s
            Qinv[j, i] = s


@njit(cache=True, fastmath=_FM, inline="always")
def _bw(ndx, nu, na, tri, Af, Bf, lx, lxx, lu, xs, us, p, tv, wu, wdu, lb, ub, mu, second,
        use_box, use_du, k, Knew, knew):
    """One Riccati sweep at regularisation ``mu``: gains into Knew, knew.

    Returns (ok, ΔV₁, ΔV₂); ok False when a Cholesky factorisation fails.

    Structure used (z = [δx; u_prev] the augmented state, n = ndx + na): the next
    augmented state is [A δx + B δu; δu], so with F = [A B] (ndx × (ndx+nu)) and V'
    partitioned into Vss (ndx×ndx), Vsp (ndx×na), Vpp (na×na), vs, vp:
    H = Fᵀ Vss F gives Qxx (state block) and the Bᵀ·A / Bᵀ·B parts of Qux and Quu;
    Y = Fᵀ [Vss Vsp] is formed once, skipping the structural zeros of F (about half
    of the helicopter's entries) with dense inner loops; only the upper triangles of
    the symmetric H and Vxx are computed.
    """
    T = us.shape[0]
    n = ndx + na
    nz = ndx + nu
    Y = np.empty((nz, n))
    Yt = np.empty((ndx, nz))
    H = np.empty((nz, nz))
    g = np.empty(nz)
    Vx = np.empty(n)
    Vxx = np.empty((n, n))
    Qx = np.empty(n)
    Qu = np.empty(nu)
    Qxx = np.empty((n, n))
    Qux = np.empty((nu, n))
    Quu = np.empty((nu, nu))
    Quur = np.empty((nu, nu))
    L = np.empty((nu, nu))
    Linv = np.empty((nu, nu))
    Qinv = np.empty((nu, nu))
    kk = np.empty(nu)
    lo = np.empty(nu)
    hi = np.empty(nu)
    free = np.empty(nu, dtype=np.int64)
    Lf = np.empty((nu, nu))
    Hf = np.empty((nu, nu))
    bcol = np.empty(nu)
    scol = np.empty(nu)
    fidx = np.empty(nu, dtype=np.int64)
    kw = np.zeros(nu)
    dV1 = 0.0
    dV2 = 0.0
    for i in range(n):
        Vx[i] = lx[T, i]
        for j in range(n):
            Vxx[i, j] = 0.0
    for i in range(ndx):
        for j in range(ndx):
            Vxx[i, j] = lxx[T, i, j]
    for t in range(T - 1, -1, -1):
        A = Af[t]
        B = Bf[t]
        # Y = Fᵀ [Vss Vsp] (nz × n);  g = Fᵀ vs   (branch on structural zeros)
        for c in range(nz):
            g[c] = 0.0
            for j in range(n):
                Y[c, j] = 0.0
        for r in range(ndx):
            vr = Vx[r]
            for c in range(ndx):
                f = A[r, c]
                if f != 0.0:
                    g[c] += f * vr
                    for j in range(n):
                        Y[c, j] += f * Vxx[r, j]
            for c in range(nu):
                f = B[r, c]
                if f != 0.0:
                    g[ndx + c] += f * vr
                    for j in range(n):
                        Y[ndx + c, j] += f * Vxx[r, j]
        # H = Fᵀ Vss F, upper triangle: H[c, d] = Σ_r F[r, c] (Vss F)[r, d], (Vss F)[r, d] = Y[d, r]
        for r in range(ndx):
            for d in range(nz):
                Yt[r, d] = Y[d, r]
        for c in range(nz):
            for d in range(nz):
                H[c, d] = 0.0
        for r in range(ndx):
            for c in range(ndx):
                f = A[r, c]
                if f != 0.0:
                    for d in range(c if tri else 0, nz):
                        H[c, d] += f * Yt[r, d]
            for c in range(nu):
                f = B[r, c]
                if f != 0.0:
                    for d in range(ndx + c if tri else 0, nz):
                        H[ndx + c, d] += f * Yt[r, d]
        # Q blocks
        for i in range(ndx):
            Qx[i] = lx[t, i] + g[i]
            for j in range(i, ndx):
                v = lxx[t, i, j] + H[i, j]
                Qxx[i, j] = v
                Qxx[j, i] = v
            for j in range(na):
                Qxx[i, ndx + j] = 0.0
                Qxx[ndx + j, i] = 0.0
        for a in range(na):
            Qx[ndx + a] = lx[t, ndx + a]
            for b in range(na):
                Qxx[ndx + a, ndx + b] = 0.0
            Qxx[ndx + a, ndx + a] = wdu[t, a]
        for a in range(nu):
            s = lu[t, a] + g[ndx + a]
            if use_du:
                s += Vx[ndx + a]
            Qu[a] = s
            # Qux state part: (Bᵀ Vss A)[a, j] = H[j, ndx+a];  + (Vps A)[a, j] = Y[j, ndx+a]
            for j in range(ndx):
                Qux[a, j] = H[j, ndx + a] + (Y[j, ndx + a] if use_du else 0.0)
            for j in range(na):
                Qux[a, ndx + j] = -wdu[t, a] if j == a else 0.0
            for b in range(a, nu):
                s = H[ndx + a, ndx + b]
                if use_du:
                    s += Y[ndx + b, ndx + a] + Y[ndx + a, ndx + b] + Vxx[ndx + a, ndx + b]
                Quu[a, b] = s
                Quu[b, a] = s
            Quu[a, a] += wu[t, a] + (wdu[t, a] if use_du else 0.0)
        if second:
            _hess(xs[t], us[t], t, p, tv, Vx, Qxx, Qux, Quu)
        for a in range(nu):
            for b in range(nu):
                Quur[a, b] = 0.5 * (Quu[a, b] + Quu[b, a])
            Quur[a, a] += mu
        # ---- gains ----
        if not _chol(Quur, L, nu):
            return False, dV1, dV2
        _chol_inv(L, Linv, Qinv, nu)
        for a in range(nu):
            s = 0.0
            for b in range(nu):
                s -= Qinv[a, b] * Qu[b]
            kk[a] = s
        nclamp = 0
        if use_box:
            for a in range(nu):
                lo[a] = lb[t, a] - us[t, a]
                hi[a] = ub[t, a] - us[t, a]
                if kk[a] < lo[a] or kk[a] > hi[a]:
                    nclamp += 1
        Kt = Knew[t]
        kt = knew[t]
        if nclamp == 0:
            for a in range(nu):
                kt[a] = kk[a]
                for j in range(n):
                    Kt[a, j] = 0.0
                for b in range(nu):
                    qi = -Qinv[a, b]
                    for j in range(n):
                        Kt[a, j] += qi * Qux[b, j]
        else:
            for a in range(nu):
                kw[a] = min(hi[a], max(lo[a], k[t, a]))
            if not box_qp(Quur, Qu, lo, hi, kw, free, nu):
                return False, dV1, dV2
            nf = 0
            for a in range(nu):
                kt[a] = kw[a]
                if free[a] == 1:
                    fidx[nf] = a
                    nf += 1
            for a in range(nu):
                for j in range(n):
                    Kt[a, j] = 0.0
            if nf > 0:
                for a in range(nf):
                    for b in range(nf):
                        Hf[a, b] = Quur[fidx[a], fidx[b]]
                if not _chol(Hf, Lf, nf):
                    return False, dV1, dV2
                for j in range(n):
                    for a in range(nf):
                        bcol[a] = Qux[fidx[a], j]
                    _chol_solve(Lf, bcol, scol, nf)
                    for a in range(nf):
                        Kt[fidx[a], j] = -scol[a]
        # ---- value function ----
        # Vx = Qx + Kᵀ Qu, Vxx = Qxx + Quxᵀ K (upper triangle, mirrored): exact for the
        # free-block gains of box-DDP at μ = 0 (Kᵀ Quu K = −Kᵀ Qux); the k terms of the
        # policy-value form (Tassa 2012) are left out as in Crocoddyl: they vanish at
        # convergence, and measured on flip problems (T = 80..200, 15 starts) keeping
        # them led to worse local optima (sum of costs +0.4 %) in more iterations.
        for a in range(nu):
            s = 0.0
            for b in range(nu):
                s += Quu[a, b] * kt[b]
            dV1 += kt[a] * Qu[a]
            dV2 += 0.5 * kt[a] * s
        for j in range(n):
            s = Qx[j]
            for a in range(nu):
                s += Kt[a, j] * Qu[a]
            Vx[j] = s
        for i in range(n):
            for j in range(i, n):
                Vxx[i, j] = Qxx[i, j]
            for a in range(nu):
                qa = Qux[a, i]
                for j in range(i, n):
                    Vxx[i, j] += qa * Kt[a, j]
        for i in range(n):
            for j in range(i + 1, n):
                Vxx[j, i] = Vxx[i, j]
    return True, dV1, dV2


@njit(cache=True, fastmath=_FM)
def _backward(Af, Bf, lx, lxx, lu, xs, us, p, tv, wu, wdu, lb, ub, mu, second, use_box, use_du,
              k, Knew, knew):
    """One Riccati sweep (see :func:`_bw`); the 12-state/4-input/Δu case is compiled with
    constant sizes (unrolled loops) and forms only the upper triangle of H (other sizes:
    full rows, measured faster without constant sizes)."""
    nu = us.shape[1]
    ndx = Af.shape[1]
    if ndx == 12 and nu == 4 and use_du:
        return _bw(12, 4, 4, True, Af, Bf, lx, lxx, lu, xs, us, p, tv, wu, wdu, lb, ub, mu,
                   second, use_box, True, k, Knew, knew)
    return _bw(ndx, nu, nu if use_du else 0, False, Af, Bf, lx, lxx, lu, xs, us, p, tv, wu, wdu,
               lb, ub, mu, second, use_box, use_du, k, Knew, knew)


@njit(cache=True, fastmath=_FM)
def _core(x0, xs_in, us_in, K_in, p, tv, xref, uref, wx, wu, wdu, rdu, u_prev0, lb, ub, opts,
          xs, us, K, k, hist, info):
    """Box-DDP / iLQR solve; see :func:`aerobat.control.ilqr.solve` for the contract.

    ``rdu`` (T, nu): the Δu reference (the stage's Δu term is ``wdu (u_t − u_{t−1} − rdu_t)²``).

    Outputs (preallocated): xs (T+1, nx), us (T, nu), K (T, nu, n), k (T, nu),
    hist (max_iter+1,), info (N_INFO,). n = ndx (+ nu when Δu is penalised).
    """
    T = us_in.shape[0]
    nu = us_in.shape[1]
    nx = x0.shape[0]
    ndx = wx.shape[1]
    max_iter = int(opts[O_MAX_ITER])
    min_iter = int(opts[O_MIN_ITER])
    tol_dec = opts[O_TOL_DECREMENT]
    tol_cost = opts[O_TOL_COST]
    mu = opts[O_MU0]
    mu_min = opts[O_MU_MIN]
    mu_max = opts[O_MU_MAX]
    mu_inc = opts[O_MU_INC]
    mu_dec = opts[O_MU_DEC]
    c1 = opts[O_C1]
    beta = opts[O_LS_BETA]
    min_alpha = opts[O_LS_MIN_ALPHA]
    second = opts[O_SECOND_ORDER] != 0.0
    use_box = opts[O_USE_BOX] != 0.0
    use_du = opts[O_USE_DU] != 0.0
    na = nu if use_du else 0
    n = ndx + na

    # workspaces
    xn = np.empty((T + 1, nx))
    un = np.empty((T, nu))
    Af = np.empty((T, ndx, ndx))
    Bf = np.empty((T, ndx, nu))
    lx = np.empty((T + 1, n))
    lxx = np.empty((T + 1, ndx, ndx))
    lu = np.empty((T, nu))
    e = np.empty(ndx)
    dxv = np.empty(n)
    Knew = np.empty((T, nu, n))
    knew = np.empty((T, nu))

    # initial rollout: u = us_in + K_in (x - xs_in) from x0 (K_in = 0: open loop)
    zk = np.zeros((T, nu))
    cost = _forward(0.0, K_in, zk, xs_in, us_in, xs, us, x0, p, tv, xref, uref, wx, wu, wdu, rdu,
                    u_prev0, lb, ub, use_box, use_du, e, dxv)
    hist[0] = cost
    nh = 1
    reason = R_MAX_ITER
    iters = 0
    alpha_last = 0.0
    decrement = np.inf
    for t in range(T):
        for i in range(nu):
            k[t, i] = 0.0
            for j in range(n):
                K[t, i, j] = K_in[t, i, j]
    if not math.isfinite(cost):
        info[I_ITERATIONS] = 0
        info[I_REASON] = R_NONFINITE_INITIAL
        info[I_COST] = cost
        info[I_MU] = mu
        info[I_N_HIST] = 1
        info[I_LAST_ALPHA] = 0.0
        info[I_DECREMENT] = np.inf
        return

    it = 0
    while it < max_iter:
        _derivatives(xs, us, p, tv, xref, uref, wx, wu, wdu, rdu, u_prev0, use_du, Af, Bf, lx,
                     lxx, lu)
        while True:
            ok, dV1, dV2 = _backward(Af, Bf, lx, lxx, lu, xs, us, p, tv, wu, wdu, lb, ub, mu,
                                     second, use_box, use_du, k, Knew, knew)
            if ok:
                break
            mu = max(mu_min, mu * mu_inc)
            if mu > mu_max:
                reason = R_REGULARISATION_LIMIT
                break
        if reason == R_REGULARISATION_LIMIT:
            break

        decrement = -(dV1 + dV2)
        if it >= min_iter and abs(dV1) <= tol_dec * (1.0 + abs(cost)):
            for t in range(T):
                for i in range(nu):
                    k[t, i] = knew[t, i]
                    for j in range(n):
                        K[t, i, j] = Knew[t, i, j]
            reason = R_CONVERGED_DECREMENT
            break

        # ---------------- line search ----------------
        alpha = 1.0
        accepted = False
        new_cost = np.inf
        while alpha >= min_alpha:
            new_cost = _forward(alpha, Knew, knew, xs, us, xn, un, x0, p, tv, xref, uref,
                                wx, wu, wdu, rdu, u_prev0, lb, ub, use_box, use_du, e, dxv)
            if math.isfinite(new_cost):
                expected = -(alpha * dV1 + alpha * alpha * dV2)
                actual = cost - new_cost
                if expected > 0.0:
                    if actual >= c1 * expected:
                        accepted = True
                        break
                elif actual >= 0.0:
                    accepted = True
                    break
            alpha *= beta
        it += 1
        for t in range(T):
            for i in range(nu):
                k[t, i] = knew[t, i]
                for j in range(n):
                    K[t, i, j] = Knew[t, i, j]
        if accepted:
            iters += 1
            alpha_last = alpha
            old = cost
            cost = new_cost
            for t in range(T + 1):
                for i in range(nx):
                    xs[t, i] = xn[t, i]
            for t in range(T):
                for i in range(nu):
                    us[t, i] = un[t, i]
            hist[nh] = cost
            nh += 1
            mu = mu * mu_dec
            if mu < mu_min:
                mu = 0.0
            if it >= min_iter and old - cost <= tol_cost * (1.0 + abs(cost)):
                reason = R_CONVERGED_COST
                break
        else:
            mu = max(mu_min, mu * mu_inc)
            if mu > mu_max:
                reason = R_LINE_SEARCH_FAILED
                break

    info[I_ITERATIONS] = iters
    info[I_REASON] = reason
    info[I_COST] = cost
    info[I_MU] = mu
    info[I_N_HIST] = nh
    info[I_LAST_ALPHA] = alpha_last
    info[I_DECREMENT] = decrement


_USER_CORES: dict = {}


def _cache_dir():
    import os
    import pathlib

    d = os.environ.get("AEROBAT_KERNEL_CACHE")
    p = pathlib.Path(d) if d else pathlib.Path.home() / ".cache" / "aerobat" / "kernels"
    p.mkdir(parents=True, exist_ok=True)
    return p


def make_core(step, jac, hess, diff, ddiff):
    """A ``_core`` kernel with user njit functions bound as its model (memoised).

    When all five functions are importable module-level functions, the kernel
    source is written once to a generated module in the kernel cache directory
    (``$AEROBAT_KERNEL_CACHE`` or ``~/.cache/aerobat/kernels``) importing them,
    so Numba's on-disk cache works across processes; otherwise (closures,
    ``__main__``) a per-process copy is compiled.
    """
    import hashlib
    import importlib.util
    import os

    key = (step, jac, hess, diff, ddiff)
    if key in _USER_CORES:
        return _USER_CORES[key]
    src = inspect.getsource(sys.modules[__name__])
    names = ("_step", "_jac", "_hess", "_diff", "_ddiff")
    funcs = dict(zip(names, key, strict=True))
    importable = all(
        getattr(f, "__module__", "__main__") not in ("__main__", None)
        and "<locals>" not in getattr(f, "__qualname__", "<locals>")
        for f in key
    )
    if importable:
        lines = [f"from {f.__module__} import {f.__name__} as {n}" for n, f in funcs.items()]
        head, tail = src.split("from aerobat.control.systems import builtin_ddiff as _ddiff\n", 1)
        tail = tail.split("from aerobat.control.systems import builtin_step as _step\n", 1)[1]
        gen = head + "\n".join(lines) + "\n" + tail.split("\n\n_USER_CORES")[0] + "\n"
        h = hashlib.sha1(gen.encode()).hexdigest()[:16]
        path = _cache_dir() / f"aerobat_user_core_{h}.py"
        if not path.exists():
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(gen)
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(f"aerobat_user_core_{h}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        core = mod._core
    else:
        ns: dict = {"__name__": "aerobat.control._kernels_user"}
        exec(compile(src.replace("cache=True", "cache=False"),
                     "<aerobat.control._kernels user copy>", "exec"), ns)
        ns.update(funcs)
        core = ns["_core"]
    _USER_CORES[key] = core
    return core
