"""EM and the learning loop: M-step against dense Gaussian moments, monotone EM on a
linear-Gaussian chain with fixed alignment, recovery of known warps on synthetic data,
outliers, masks and too few demonstrations."""

import dataclasses

import numpy as np
import pytest

from aerobat.geometry import hover_state
from aerobat.model.crude_dynamics import CrudeModelParams, crude_rollout
from aerobat.trajectory.eks import rts_smoother
from aerobat.trajectory.em import Observations, em_noise_update, learn_trajectory
from aerobat.trajectory.model import Demo, LearnOptions, observed_bias


def _linear_chain(rng, T=40, n=3, nb=2, q_true=(0.05, 0.2, 0.1), r_true=(0.3, 0.5)):
    F = np.tile(np.array([[0.95, 0.1], [-0.1, 0.9]]), (T - 1, 1, 1))[:, :nb, :nb]
    c = np.zeros((T - 1, n))
    x = np.zeros((T, n))
    for t in range(T - 1):
        x[t + 1, :nb] = F[t] @ x[t, :nb]
        x[t + 1, nb:] = x[t, nb:]
        x[t + 1] += rng.normal(scale=np.sqrt(q_true))
    # observation dim 0: e_0 + e_2 ("drift"), dim 1: e_1, two "demos" with scales 1 and 2
    rows = []
    for t in range(T):
        for k, sc in enumerate((1.0, 2.0)):
            if rng.random() < 0.8:
                rows.append((t, 0, 2, x[t, 0] + x[t, 2] + rng.normal(scale=np.sqrt(
                    r_true[0] / sc)), sc, 0, k))
            if rng.random() < 0.8:
                rows.append((t, 1, -1, x[t, 1] + rng.normal(scale=np.sqrt(r_true[1] / sc)), sc,
                             1, k))
    rows.sort(key=lambda r: r[0])
    arr = list(zip(*rows, strict=True))
    t = np.array(arr[0], np.int64)
    obs = Observations(np.searchsorted(t, np.arange(T + 1)).astype(np.int64), t,
                       np.array(arr[1], np.int64), np.array(arr[2], np.int64), np.array(arr[3]),
                       np.array(arr[4]), np.array(arr[5], np.int64), np.array(arr[6], np.int64))
    return F, c, obs, np.zeros(n), np.eye(n)


def _dense_posterior(F, c, obs, m0, P0, q, R):
    T, n = F.shape[0] + 1, m0.size
    N = T * n
    mu, Sig = _dense_prior(F, c, m0, P0, q)
    H = np.zeros((obs.r.size, N))
    for i in range(obs.r.size):
        H[i, obs.t[i] * n + obs.a[i]] += 1
        if obs.b[i] >= 0:
            H[i, obs.t[i] * n + obs.b[i]] += 1
    Rm = np.diag(R[obs.dim] / obs.scale)
    K = Sig @ H.T @ np.linalg.inv(H @ Sig @ H.T + Rm)
    return mu + K @ (obs.r - H @ mu), Sig - K @ H @ Sig, H


def test_m_step_matches_dense_moments():
    rng = np.random.default_rng(0)
    F, c, obs, m0, P0 = _linear_chain(rng, T=12)
    q = np.array([0.1, 0.1, 0.1])
    R = np.array([1.0, 1.0])
    res = rts_smoother(m0, P0, F, c, q, obs.ptr, obs.a, obs.b, obs.r, obs.precision(R))
    qn, Rn = em_noise_update(res, F, c, obs, 2)
    mp, Pp, H = _dense_posterior(F, c, obs, m0, P0, q, R)
    T, n = F.shape[0] + 1, m0.size
    # E[(e_{t+1} - F e_t - c)^2] from the dense joint
    want = np.zeros(n)
    for t in range(T - 1):
        Fn = np.eye(n)
        Fn[:2, :2] = F[t]
        L = np.zeros((n, T * n))
        L[:, (t + 1) * n:(t + 2) * n] = np.eye(n)
        L[:, t * n:(t + 1) * n] -= Fn
        mean = L @ mp - c[t]
        want += mean ** 2 + np.diag(L @ Pp @ L.T)
    np.testing.assert_allclose(qn, want / (T - 1), rtol=1e-8)
    res_mean = obs.r - H @ mp
    e2 = obs.scale * (res_mean ** 2 + np.einsum("ij,jk,ik->i", H, Pp, H))
    for d in range(2):
        np.testing.assert_allclose(Rn[d], e2[obs.dim == d].mean(), rtol=1e-8)


def test_em_log_likelihood_never_decreases_with_fixed_alignment():
    rng = np.random.default_rng(1)
    F, c, obs, m0, P0 = _linear_chain(rng, T=200)
    q = np.array([1.0, 0.01, 0.5])
    R = np.array([0.01, 3.0])
    lls = []
    for _ in range(25):
        res = rts_smoother(m0, P0, F, c, q, obs.ptr, obs.a, obs.b, obs.r, obs.precision(R),
                           lag_one=False)
        lls.append(res.loglik)
        q, R = em_noise_update(res, F, c, obs, 2)
    d = np.diff(lls)
    assert np.all(d >= -1e-8 * np.abs(lls[1:])), d
    assert lls[-1] > lls[0] + 10.0


# ---------------------------------------------------------------------------------------
# synthetic demonstrations of a crude-model trajectory with known warps

RATE = 25.0
FACTOR = 2.0
DT_H = 1.0 / (RATE * FACTOR)


def _truth(T=260):
    p = CrudeModelParams()
    tt = np.arange(T) * DT_H
    u = np.tile(p.hover_controls(), (T, 1))
    u[:, 1] += 0.08 * np.sin(2 * np.pi * tt / 2.5)       # pitch back and forth
    u[:, 0] += 0.05 * np.sin(2 * np.pi * tt / 1.7)
    u[:, 3] += 0.05 * np.sin(2 * np.pi * tt / 3.0)
    x = crude_rollout(hover_state((0, 0, -20)), u[:-1], p, DT_H)
    return p, x, u


def _warp(rng, end, N, d):
    """Random steps in {1, 2, 3} drawn with probabilities d (first half; reversed d in the
    second), then nudged one at a time until they end exactly at hidden step ``end``."""
    half = (N - 1) // 2   # slow then fast (or the reverse): far from a linear stretch
    steps = np.concatenate([rng.choice([1, 2, 3], size=half, p=d),
                            rng.choice([1, 2, 3], size=N - 1 - half, p=d[::-1])])
    while steps.sum() != end:
        i = int(rng.integers(0, N - 1))
        if steps.sum() > end and steps[i] > 1:
            steps[i] -= 1
        elif steps.sum() < end and steps[i] < 3:
            steps[i] += 1
    return np.concatenate([[0], np.cumsum(steps)])


def _demo(rng, p, x, u, tau, noise=1.0, name=""):
    N = tau.size
    y = x[tau].copy()
    y[:, 0:3] += rng.normal(scale=0.05 * noise, size=(N, 3))
    y[:, 7:10] += rng.normal(scale=0.05 * noise, size=(N, 3))
    y[:, 10:13] += rng.normal(scale=0.03 * noise, size=(N, 3))
    ang = rng.normal(scale=0.01 * noise, size=(N, 3))
    for j in range(N):   # small attitude noise: q ⊗ exp(a)
        th = np.linalg.norm(ang[j])
        e = np.concatenate([[np.cos(th / 2)], np.sin(th / 2) * ang[j] / max(th, 1e-12)])
        w0, x0, y0, z0 = y[j, 3:7]
        w1, x1, y1, z1 = e
        y[j, 3:7] = [w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1, w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
                     w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1, w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1]
    uu = u[tau] + rng.normal(scale=0.01 * noise, size=(N, 4))
    return Demo(np.arange(N) / RATE, y, uu, observed_bias(y, uu, p.to_array(), 1.0 / RATE), name)


def _demos(seed=0, M=4):
    rng = np.random.default_rng(seed)
    p, x, u = _truth()
    taus, demos = [], []
    # lengths averaging H / 2 and warps ending near H - 1: the true hidden clock is then
    # the one the learner assumes (H = 2 mean N); only its overall rate is ambiguous
    H = x.shape[0]
    Ns = [H // 2 - 8, H // 2 + 6, H // 2 - 3, H // 2 + 5][:M] if M <= 4 else [H // 2] * M
    for k in range(M):
        d = [(0.4, 0.5, 0.1), (0.1, 0.5, 0.4), (0.3, 0.6, 0.1), (0.1, 0.6, 0.3)][k % 4]
        N = Ns[k]
        tau = _warp(rng, H - 1 - int(rng.integers(0, 4)), N, d)
        taus.append(tau)
        demos.append(_demo(rng, p, x, u, tau, name=f"syn{k}"))
    return p, x, u, taus, demos


OPTS = LearnOptions(rate_hz=RATE, hidden_factor=FACTOR, max_iter=40, band_s=1.0)


def _shift_rms(a, b, s):
    """RMS distance between a[t] and b[t + s] over the common range."""
    a = a[max(0, -s):]
    b = b[max(0, s):]
    n = min(len(a), len(b))
    return float(np.sqrt(np.mean(np.sum((a[:n] - b[:n]) ** 2, axis=1))))


@pytest.mark.parametrize("drift,tol", [(False, 1.0), (True, 2.0)])
def test_recovers_known_warps_on_synthetic_data(drift, tol):
    p, x, u, taus, demos = _demos(0)
    lt = learn_trajectory(demos, p, options=dataclasses.replace(OPTS, drift=drift))
    # the hidden clock's origin is free by about a step during the initial hover, so
    # compare warps up to one common offset (in hidden steps)
    off = np.median(np.concatenate([lt.taus[k] - taus[k] for k in range(len(demos))]))
    assert abs(off) <= 2
    errs = [np.mean(np.abs(lt.taus[k] - taus[k] - off)) for k in range(len(demos))]
    assert max(errs) <= tol, errs
    # the initial (linear) alignment was much worse
    H = round(FACTOR * np.mean([d.n for d in demos]))
    lin = [np.mean(np.abs(np.rint(np.arange(t.size) * (H - 1) / (t.size - 1)) - t))
           for t in taus]
    assert np.mean(errs) < 0.25 * np.mean(lin), (errs, lin)
    # the learned trajectory (shifted by the same offset) is closer to the truth than the
    # demonstrations are
    demo_err = np.mean([_shift_rms(d.x[:, 0:3], x[taus[k], 0:3], 0)
                        for k, d in enumerate(demos)])
    pos = _shift_rms(lt.x[:, 0:3], x[:, 0:3], -int(round(off)))
    assert pos < (0.5 if not drift else 1.5) * demo_err, (pos, demo_err)
    assert np.all(np.isfinite(lt.loglik))
    assert lt.weights.tolist() == [1.0] * 4
    assert lt.converged


def _wrong_maneuver(p, x, u, tau):
    """A demonstration of another maneuver (opposite pitch stick and a roll oscillation)
    sampled at the hidden steps ``tau``."""
    u2 = u.copy()
    tt = np.arange(len(u)) * DT_H
    u2[:, 0] += 0.3 * np.sin(2 * np.pi * tt / 2.0)
    u2[:, 1] = 2 * p.hover_controls()[1] - u[:, 1]
    x2 = crude_rollout(x[0], u2[:-1], p, DT_H)
    return _demo(np.random.default_rng(7), p, x2, u2, tau, name="wrong maneuver")


def test_outlier_demonstration_is_excluded_with_a_message():
    p, x, u, taus, demos = _demos(1)
    bad = _wrong_maneuver(p, x, u, taus[0])
    with pytest.warns(UserWarning, match="wrong maneuver"):
        lt = learn_trajectory(demos + [bad], p, options=OPTS)
    assert lt.weights[-1] == 0.0 and np.all(lt.weights[:-1] == 1.0)
    assert any("wrong maneuver" in m for m in lt.messages)


def test_masked_samples_are_not_used():
    p, x, u, taus, demos = _demos(2, M=3)
    d0 = demos[0]
    xm = d0.x.copy()
    um = d0.u.copy()
    xm[30:45] = np.nan
    um[30:45] = np.nan
    xm[31:44] = 1e6  # garbage inside the NaN stretch must not matter ...
    xm[30:45] = np.nan   # ... because the stretch is masked as a whole
    masked = Demo(d0.t, xm, um, observed_bias(xm, um, p.to_array(), 1 / RATE), "masked")
    assert np.isnan(masked.b[29:45]).all()
    lt = learn_trajectory([masked] + demos[1:], p, options=OPTS)
    assert np.all(np.isfinite(lt.x))
    assert np.isnan(lt.demo_x[0][30:45]).all()
    off = np.median(lt.taus[1] - taus[1])
    err = np.mean(np.abs(lt.taus[0] - taus[0] - off))
    assert err <= 2.0


def test_too_few_demonstrations():
    p, x, u, taus, demos = _demos(0, M=2)
    with pytest.raises(ValueError, match="at least 2"):
        learn_trajectory(demos[:1], p, options=OPTS)


def test_demo_scale_m_step_is_a_conditional_maximum():
    """Per-demonstration scales: the ECM update must not lower the expected complete-data
    observation log-likelihood Σ −½[log(var·s) + E[e²]/(var·s)] (computed here directly)."""
    from aerobat.trajectory.em import GROUP, _obs_e2, demo_scale_update

    rng = np.random.default_rng(4)
    F, c, obs, m0, P0 = _linear_chain(rng, T=60)
    obs.dim = obs.dim.copy()
    obs.dim[obs.dim == 1] = 6            # put the second component in another group
    q = np.array([0.05, 0.2, 0.1])
    var = np.full(22, 0.7)
    s = np.ones((2, 6))
    res = rts_smoother(m0, P0, F, c, q, obs.ptr, obs.a, obs.b, obs.r,
                       1.0 / (var[obs.dim] * s[obs.k, GROUP[obs.dim]]))
    e2 = _obs_e2(res.m, res.P, obs.t, obs.a, obs.b, obs.c, obs.r)

    def Q(v, sc):
        w = v[obs.dim] * sc[obs.k, GROUP[obs.dim]]
        return float(np.sum(-0.5 * (np.log(w) + e2 / w)))

    v2, s2 = demo_scale_update(res, obs, var, s)
    assert Q(v2, s2) >= Q(var, s) - 1e-9
    # demo 1 was simulated with half the noise variance: its scales come out smaller
    assert s2[1, 0] < s2[0, 0] and s2[1, 2] < s2[0, 2]


def test_prepare_demo_masks_gaps_instead_of_interpolating():
    from aerobat.trajectory.model import prepare_demo

    t = np.arange(0, 2.0, 0.01)
    t = np.delete(t, np.arange(50, 80))            # 0.3 s of lost samples
    x = np.tile(hover_state((0, 0, -5)), (t.size, 1))
    x[:, 0] = t                                     # position = time, to see which sample
    u = np.zeros((t.size, 4))
    d = prepare_demo(t, x, u, 20.0, CrudeModelParams().to_array(), "gap")
    grid = np.arange(d.n) * 0.05
    # brute force: the sample nearest each grid point, if within a quarter period
    dist = np.abs(t[None, :] - grid[:, None])
    near = np.argmin(dist, axis=1)
    lost = dist[np.arange(d.n), near] > 0.0125
    assert lost.sum() == 5      # 0.55 … 0.75 s
    assert np.isnan(d.x[lost]).all() and np.isnan(d.u[lost]).all()
    np.testing.assert_allclose(d.x[~lost, 0], t[near[~lost]], atol=1e-12)
    # observed biases next to the gap are masked too
    j = np.where(lost)[0]
    assert np.isnan(d.b[j[0] - 1]).all() and np.isnan(d.b[-1]).all()


def test_demonstrations_of_very_different_lengths():
    p, x, u, taus, demos = _demos(3, M=3)
    rng = np.random.default_rng(9)
    H = x.shape[0]
    long_tau = _warp(rng, H - 1, int(0.75 * H), (0.6, 0.35, 0.05))    # slow: 1.5x samples
    short_tau = _warp(rng, H - 1, int(0.36 * H), (0.05, 0.35, 0.6))   # fast: 0.7x samples
    extra = [_demo(rng, p, x, u, long_tau, name="slow"), _demo(rng, p, x, u, short_tau,
                                                              name="fast")]
    lt = learn_trajectory(demos + extra, p, options=dataclasses.replace(OPTS, drift=False))
    true = taus + [long_tau, short_tau]
    # H = 2 mean N is 3-4 % longer than the true hidden length here, so the learned
    # clock may run at a slightly different rate: compare up to one common affine map
    tl = np.concatenate(lt.taus).astype(float)
    tt = np.concatenate(true).astype(float)
    a, b = np.polyfit(tt, tl, 1)
    assert abs(a - 1) < 0.1
    errs = [np.mean(np.abs(lt.taus[k] - (a * true[k] + b))) for k in range(5)]
    assert max(errs) <= 2.0, errs
    assert np.all(lt.weights == 1.0)


def test_too_long_and_too_short_demonstrations_are_reported():
    p, x, u, taus, demos = _demos(0, M=2)
    d = demos[0]
    short = Demo(d.t[:40], d.x[:40], d.u[:40], d.b[:40], "short one")
    with pytest.warns(UserWarning, match="short one"):
        learn_trajectory([demos[1], demos[1], short], p,
                         options=dataclasses.replace(OPTS, max_iter=2, min_iter=0))
    n = 5 * demos[1].n      # H = 2 mean N = 2 (5 + 1 + 1) N / 3 < 5 N
    long = Demo(np.arange(n) / RATE, np.tile(d.x[:1], (n, 1)), np.tile(d.u[:1], (n, 1)),
                np.full((n, 6), np.nan), "long one")
    with pytest.raises(ValueError, match="long one.*longer than the hidden trajectory"):
        learn_trajectory([demos[1], demos[1], long], p, options=OPTS)


def test_excluded_demonstration_does_not_shape_the_result():
    """With an outlier excluded, the result is that of learning from the others alone
    (the outlier set the hidden length and the initial nominal before it was found)."""
    p, x, u, taus, demos = _demos(1)
    short = np.unique(np.rint(np.linspace(0, taus[0][-1], int(0.8 * taus[0].size))))
    bad = _wrong_maneuver(p, x, u, short.astype(np.int64))
    with pytest.warns(UserWarning, match="wrong maneuver"):
        lt = learn_trajectory(demos + [bad], p, options=OPTS)
    alone = learn_trajectory(demos, p, options=OPTS)
    assert lt.weights.tolist() == [1.0] * len(demos) + [0.0]
    np.testing.assert_array_equal(lt.x, alone.x)
    for k in range(len(demos)):
        np.testing.assert_array_equal(lt.taus[k], alone.taus[k])
    # the excluded one is aligned to the result (valid steps, inside it) and kept for plots
    tb = lt.taus[-1]
    assert tb[0] == 0 and np.all(np.diff(tb) >= 1) and np.all(np.diff(tb) <= 3)
    assert tb[-1] < lt.t.size and lt.demo_x[-1].shape == bad.x.shape
    assert np.all(lt.drift[-1] == 0.0)
    assert any("learned again" in m for m in lt.messages)


def test_three_term_observations_match_a_dense_gaussian():
    """Observations ``r = e_a (+ e_b) + e_c + v`` (the shared drift's third term, and one
    with no ``b`` but a ``c``): the smoother's marginals, log-likelihood and M-step
    against the dense joint Gaussian and SciPy's multivariate normal density."""
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(5)
    T, n = 10, 4
    F = np.tile(np.array([[0.95, 0.1], [-0.1, 0.9]]), (T - 1, 1, 1))
    c = np.zeros((T - 1, n))
    rows = []
    for t in range(T):
        for k, sc in enumerate((1.0, 2.0)):
            rows.append((t, 0, 2, 3, rng.normal(), sc, 0, k))     # e_0 + e_2 + e_3
            if rng.random() < 0.7:
                rows.append((t, 1, -1, 3, rng.normal(), sc, 1, k))  # e_1 + e_3
    arr = list(zip(*rows, strict=True))
    t = np.array(arr[0], np.int64)
    obs = Observations(np.searchsorted(t, np.arange(T + 1)).astype(np.int64), t,
                       np.array(arr[1], np.int64), np.array(arr[2], np.int64),
                       np.array(arr[4]), np.array(arr[5]), np.array(arr[6], np.int64),
                       np.array(arr[7], np.int64), np.array(arr[3], np.int64))
    m0, P0 = rng.normal(size=n) * 0.1, np.diag([1.0, 0.5, 0.3, 0.2])
    q = np.array([0.1, 0.2, 0.05, 0.02])
    R = np.array([0.4, 0.7])
    res = rts_smoother(m0, P0, F, c, q, obs.ptr, obs.a, obs.b, obs.r, obs.precision(R),
                       obs_c=obs.c)
    mu, Sig = _dense_prior(F, c, m0, P0, q)
    H = np.zeros((obs.r.size, T * n))
    for i in range(obs.r.size):
        for j in (obs.a[i], obs.b[i], obs.c[i]):
            if j >= 0:
                H[i, obs.t[i] * n + j] += 1
    Rm = np.diag(R[obs.dim] / obs.scale)
    S = H @ Sig @ H.T + Rm
    K = Sig @ H.T @ np.linalg.inv(S)
    mp, Pp = mu + K @ (obs.r - H @ mu), Sig - K @ H @ Sig
    np.testing.assert_allclose(res.m.reshape(-1), mp, atol=1e-10)
    for s in range(T):
        np.testing.assert_allclose(res.P[s], Pp[s * n:(s + 1) * n, s * n:(s + 1) * n],
                                   atol=1e-10)
    assert res.loglik == pytest.approx(multivariate_normal(H @ mu, S).logpdf(obs.r), rel=1e-9)
    _, Rn = em_noise_update(res, F, c, obs, 2)
    e2 = obs.scale * ((obs.r - H @ mp) ** 2 + np.einsum("ij,jk,ik->i", H, Pp, H))
    for d in range(2):
        np.testing.assert_allclose(Rn[d], e2[obs.dim == d].mean(), rtol=1e-8)


def _dense_prior(F, c, m0, P0, q):
    """Mean (T n,) and covariance of the stacked chain states (no observations)."""
    T, nb, n = F.shape[0] + 1, F.shape[1], m0.size
    M = np.zeros((T * n, T * n))
    S = np.zeros((T * n, T * n))
    mu = np.zeros(T * n)
    S[:n, :n] = P0
    M[:n, :n] = np.eye(n)
    mu[:n] = m0
    for t in range(T - 1):
        Fn = np.eye(n)
        Fn[:nb, :nb] = F[t]
        M[(t + 1) * n:(t + 2) * n] = Fn @ M[t * n:(t + 1) * n]
        M[(t + 1) * n:(t + 2) * n, (t + 1) * n:(t + 2) * n] += np.eye(n)
        mu[(t + 1) * n:(t + 2) * n] = Fn @ mu[t * n:(t + 1) * n] + c[t]
        S[(t + 1) * n:(t + 2) * n, (t + 1) * n:(t + 2) * n] = np.diag(q)
    return mu, M @ S @ M.T


def test_shared_drift_keeps_the_prior_from_diluting_with_more_demonstrations():
    """Every demonstration of a hover is 1 m low (the pilot's common error) and the prior
    says "in place" (std 0.3 m): with independent drifts only, the learned hover leans
    towards the common error in proportion to their number M (the prior is one
    observation, the drifts' common part costs M times); with the shared drift
    (``LearnOptions.shared_drift``) it does not depend on M."""
    from aerobat.maneuvers.priors import InPlace, annotate

    p = CrudeModelParams()
    T = 100
    u = np.tile(p.hover_controls(), (T, 1))
    x = crude_rollout(hover_state((0, 0, -20)), u[:-1], p, 1.0 / RATE)
    opts = LearnOptions(rate_hz=RATE, hidden_factor=1.0, max_iter=10, band_s=0.5)
    prior = [annotate(InPlace(center=tuple(x[0, 0:3]), std=0.3), 0.0, 100.0)]

    def offset(M, shared):
        rng = np.random.default_rng(M)
        demos = []
        for k in range(M):
            y = x.copy()
            y[:, 2] += 1.0 + 0.05 * rng.normal(size=T)
            y[:, 0:2] += 0.05 * rng.normal(size=(T, 2))
            demos.append(Demo(np.arange(T) / RATE, y, u.copy(),
                              observed_bias(y, u, p.to_array(), 1.0 / RATE), f"d{k}"))
        lt = learn_trajectory(demos, p, prior,
                              options=dataclasses.replace(opts, shared_drift=shared))
        return float(np.mean(lt.x[:, 2] - x[0, 2]))

    alone = [offset(M, False) for M in (2, 16)]
    shared = [offset(M, True) for M in (2, 16)]
    assert alone[1] > 4 * alone[0] > 0, alone          # grows about like M
    assert abs(shared[1]) < 2 * abs(shared[0]) + 0.002, shared
    assert abs(shared[1]) < 0.2 * alone[1], (shared, alone)
