"""The compiled smoother against a dense joint Gaussian; crude-model linearisation
against finite differences."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from aerobat.geometry import state_difference, state_retract
from aerobat.model.crude_dynamics import CrudeModelParams, crude_step
from aerobat.trajectory.eks import bias_jacobian_into, linearise_crude, rts_smoother


def _problem(rng, T=6, n=5, nb=3, nblk=2):
    m0 = rng.normal(size=n)
    L = rng.normal(size=(n, n))
    P0 = L @ L.T + 0.5 * np.eye(n)
    F = rng.normal(scale=0.6, size=(T - 1, nb, nb))
    c = rng.normal(size=(T - 1, n))
    q = rng.uniform(0.1, 1.0, size=(T - 1, n))
    # scalar observations r = e_a (+ e_b) + v
    rows = []
    for t in range(T):
        for _ in range(rng.integers(0, 4)):
            a = int(rng.integers(0, n))
            b = int(rng.integers(-1, n))
            if b == a:
                b = -1
            rows.append((t, a, b, rng.normal(), rng.uniform(0.5, 4.0)))
    rows.sort(key=lambda r: r[0])
    ts = np.array([r[0] for r in rows], int)
    ptr = np.searchsorted(ts, np.arange(T + 1), side="left").astype(np.int64)
    a = np.array([r[1] for r in rows], np.int64)
    b = np.array([r[2] for r in rows], np.int64)
    r = np.array([r[3] for r in rows])
    w = np.array([r[4] for r in rows])
    # block observations on the first nblk components: r_b = H e[:nblk] + v, v ~ N(0, R)
    Hb = rng.normal(size=(T, 2, nblk))
    Rb = np.array([np.diag(rng.uniform(0.3, 2.0, 2)) for _ in range(T)])
    rb = rng.normal(size=(T, 2))
    has = rng.random(T) < 0.5
    # a static observation at every step: r_s = Hs e + v, v ~ N(0, Rs), Hs constant
    Hs = rng.normal(size=(2, n))
    Rs = np.diag(rng.uniform(0.5, 2.0, 2))
    rs = rng.normal(size=(T, 2))
    return dict(Hs=Hs, Rs=Rs, rs=rs, use_static=False, T=T, n=n, nb=nb, nblk=nblk, m0=m0,
                P0=P0, F=F, c=c, q=q, ts=ts, ptr=ptr, a=a, b=b, r=r, w=w, Hb=Hb, Rb=Rb, rb=rb,
                has=has)


def _dense(pb):
    """Joint Gaussian of all e_t by explicit linear algebra; posterior and evidence."""
    T, n, nb = pb["T"], pb["n"], pb["nb"]
    N = T * n
    # e = M xi + mu, xi = [e0 - m0, w_0 .. w_{T-2}]
    M = np.zeros((N, N))
    mu = np.zeros(N)
    S = np.zeros((N, N))
    S[:n, :n] = pb["P0"]
    for t in range(T - 1):
        S[(t + 1) * n:(t + 2) * n, (t + 1) * n:(t + 2) * n] = np.diag(pb["q"][t])
    M[:n, :n] = np.eye(n)
    mu[:n] = pb["m0"]
    for t in range(T - 1):
        Fn = np.eye(n)
        Fn[:nb, :nb] = pb["F"][t]
        M[(t + 1) * n:(t + 2) * n] = Fn @ M[t * n:(t + 1) * n]
        M[(t + 1) * n:(t + 2) * n, (t + 1) * n:(t + 2) * n] += np.eye(n)
        mu[(t + 1) * n:(t + 2) * n] = Fn @ mu[t * n:(t + 1) * n] + pb["c"][t]
    Sig = M @ S @ M.T
    Hs, rs, Rs = [], [], []
    for k in range(len(pb["r"])):
        h = np.zeros(N)
        t = pb["ts"][k]
        h[t * n + pb["a"][k]] += 1
        if pb["b"][k] >= 0:
            h[t * n + pb["b"][k]] += 1
        Hs.append(h)
        rs.append(pb["r"][k])
        Rs.append(1.0 / pb["w"][k])
    H = np.array(Hs).reshape(-1, N)
    R = np.diag(Rs) if Rs else np.zeros((0, 0))
    rr = np.array(rs)
    for t in range(T):
        blocks = []
        if pb["has"][t]:
            h = np.zeros((2, N))
            h[:, t * n:t * n + pb["nblk"]] = pb["Hb"][t]
            blocks.append((h, pb["rb"][t], pb["Rb"][t]))
        if pb["use_static"]:
            h = np.zeros((2, N))
            h[:, t * n:(t + 1) * n] = pb["Hs"]
            blocks.append((h, pb["rs"][t], pb["Rs"]))
        for h, rb, Rb in blocks:
            H = np.vstack([H, h])
            rr = np.concatenate([rr, rb])
            R2 = np.zeros((R.shape[0] + 2, R.shape[0] + 2))
            R2[:R.shape[0], :R.shape[0]] = R
            R2[R.shape[0]:, R.shape[0]:] = Rb
            R = R2
    if H.shape[0] == 0:
        return mu.reshape(T, n), Sig, 0.0
    Syy = H @ Sig @ H.T + R
    K = Sig @ H.T @ np.linalg.inv(Syy)
    mpost = mu + K @ (rr - H @ mu)
    Ppost = Sig - K @ H @ Sig
    ll = multivariate_normal(H @ mu, Syy).logpdf(rr)
    return mpost.reshape(T, n), Ppost, ll


def _blocks(pb):
    T, nblk = pb["T"], pb["nblk"]
    J = np.zeros((T, nblk, nblk))
    h = np.zeros((T, nblk))
    s = np.zeros(T)
    ld = np.zeros(T)
    d = np.zeros(T, np.int64)
    for t in range(T):
        if pb["has"][t]:
            Ri = np.linalg.inv(pb["Rb"][t])
            H = pb["Hb"][t]
            J[t] = H.T @ Ri @ H
            h[t] = H.T @ Ri @ pb["rb"][t]
            s[t] = pb["rb"][t] @ Ri @ pb["rb"][t]
            ld[t] = np.linalg.slogdet(pb["Rb"][t])[1]
            d[t] = 2
    return J, h, s, ld, d


def _static(pb):
    Ri = np.linalg.inv(pb["Rs"])
    return (pb["Hs"].T @ Ri @ pb["Hs"], pb["rs"] @ Ri @ pb["Hs"],
            np.einsum("ti,ij,tj->t", pb["rs"], Ri, pb["rs"]), np.linalg.slogdet(pb["Rs"])[1], 2)


@pytest.mark.parametrize("seed,keep,static", [(0, True, False), (1, False, True),
                                              (2, True, True), (3, False, False)])
def test_smoother_matches_dense_joint_gaussian(seed, keep, static):
    pb = _problem(np.random.default_rng(seed))
    pb["use_static"] = static
    res = rts_smoother(pb["m0"], pb["P0"], pb["F"], pb["c"], pb["q"], pb["ptr"], pb["a"],
                       pb["b"], pb["r"], pb["w"], *_blocks(pb), keep_pinv=keep,
                       static=_static(pb) if static else None)
    m, P, ll = _dense(pb)
    n, T = pb["n"], pb["T"]
    np.testing.assert_allclose(res.m, m, atol=1e-8, rtol=0)
    for t in range(T):
        np.testing.assert_allclose(res.P[t], P[t * n:(t + 1) * n, t * n:(t + 1) * n],
                                   atol=1e-8, rtol=0)
    for t in range(T - 1):
        Ct = P[t * n:(t + 1) * n, (t + 1) * n:(t + 2) * n]
        np.testing.assert_allclose(res.C[t], Ct, atol=1e-8, rtol=0)
        Fn = np.eye(n)
        Fn[:pb["nb"], :pb["nb"]] = pb["F"][t]
        np.testing.assert_allclose(res.FCd[t], np.diag(Fn @ Ct), atol=1e-8, rtol=0)
    assert abs(res.loglik - ll) < 1e-8


@pytest.mark.parametrize("seed,r,keep", [(6, 2, True), (7, 1, False), (8, 0, True),
                                         (9, 3, False)])
def test_smoother_with_unit_rows_in_F_matches_dense_joint_gaussian(seed, r, keep):
    """F's rows ≥ r are unit rows (random walks, as the sticks and biases of the crude
    model's F_t): the structured prediction must give the dense posterior too.  One step
    breaks the pattern at a lower row (r is the largest over t)."""
    rng = np.random.default_rng(seed)
    pb = _problem(rng, T=7, n=6, nb=4)
    F = pb["F"]
    F[:, r:, :] = np.eye(4)[r:]
    if r >= 2:
        F[2, r - 1, :] = np.eye(4)[r - 1]   # a unit row at one step only: still general
    res = rts_smoother(pb["m0"], pb["P0"], F, pb["c"], pb["q"], pb["ptr"], pb["a"],
                       pb["b"], pb["r"], pb["w"], *_blocks(pb), keep_pinv=keep)
    m, P, ll = _dense(pb)
    n, T = pb["n"], pb["T"]
    np.testing.assert_allclose(res.m, m, atol=1e-8, rtol=0)
    for t in range(T):
        np.testing.assert_allclose(res.P[t], P[t * n:(t + 1) * n, t * n:(t + 1) * n],
                                   atol=1e-8, rtol=0)
    for t in range(T - 1):
        Ct = P[t * n:(t + 1) * n, (t + 1) * n:(t + 2) * n]
        np.testing.assert_allclose(res.C[t], Ct, atol=1e-8, rtol=0)
        Fn = np.eye(n)
        Fn[:4, :4] = F[t]
        np.testing.assert_allclose(res.FCd[t], np.diag(Fn @ Ct), atol=1e-8, rtol=0)
    assert abs(res.loglik - ll) < 1e-8


def test_smoother_without_observations_is_the_prior():
    pb = _problem(np.random.default_rng(5))
    T = pb["T"]
    res = rts_smoother(pb["m0"], pb["P0"], pb["F"], pb["c"], pb["q"],
                       np.zeros(T + 1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64),
                       np.zeros(0), np.zeros(0))
    pb["r"] = np.zeros(0)
    pb["has"][:] = False
    m, P, _ = _dense(pb)
    np.testing.assert_allclose(res.m, m, atol=1e-8)
    np.testing.assert_allclose(res.P[-1], P[-pb["n"]:, -pb["n"]:], atol=1e-8)
    assert res.loglik == 0.0


def _x(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return np.concatenate([rng.normal(size=3), q, rng.normal(size=3), rng.normal(size=3)])


def test_linearisation_matches_finite_differences():
    rng = np.random.default_rng(3)
    p = CrudeModelParams()
    dt = 0.02
    T = 3
    xn = np.array([_x(rng) for _ in range(T)])
    un = rng.uniform(-0.5, 0.5, size=(T, 4))
    bn = rng.normal(size=(T, 6))
    F, c = linearise_crude(xn, un, bn, p.to_array(), dt)
    for t in range(T - 1):
        f0 = crude_step(xn[t], un[t], p, dt, bn[t])
        np.testing.assert_allclose(c[t, :12], state_difference(xn[t + 1], f0), atol=1e-12)
        np.testing.assert_allclose(c[t, 12:16], un[t] - un[t + 1])
        # bias Jacobian by central differences in the error state of the output
        eps = 1e-6
        Bb_fd = np.zeros((12, 6))
        for j in range(6):
            d = np.zeros(6)
            d[j] = eps
            xp = crude_step(xn[t], un[t], p, dt, bn[t] + d)
            xm = crude_step(xn[t], un[t], p, dt, bn[t] - d)
            Bb_fd[:, j] = (state_difference(f0, xp) - state_difference(f0, xm)) / (2 * eps)
        np.testing.assert_allclose(F[t, :12, 16:22], Bb_fd, atol=1e-7)
        # state Jacobian block by finite differences through state_retract
        A_fd = np.zeros((12, 12))
        for j in range(12):
            e = np.zeros(12)
            e[j] = eps
            xp = crude_step(state_retract(xn[t], e), un[t], p, dt, bn[t])
            xm = crude_step(state_retract(xn[t], -e), un[t], p, dt, bn[t])
            A_fd[:, j] = (state_difference(f0, xp) - state_difference(f0, xm)) / (2 * eps)
        np.testing.assert_allclose(F[t, :12, :12], A_fd, atol=1e-6)
        assert np.array_equal(F[t, 12:, 12:], np.eye(10))
    Bb = np.empty((12, 6))
    bias_jacobian_into(xn[0], un[0], p.to_array(), dt, bn[0], Bb)
    np.testing.assert_allclose(Bb, F[0, :12, 16:22])
