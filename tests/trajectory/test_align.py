"""Time warping against brute-force enumeration, banded vs full, closed-form step counts."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerobat.trajectory.align import (
    band_around,
    d_from_tau,
    dtw_path,
    viterbi_warp,
    viterbi_warp_banded,
)


def brute_force(cost, log_d):
    """Enumerate every step sequence in {1,2,3}^(N-1) that stays below H: (best value, tau)."""
    N, H = cost.shape
    best, best_tau = np.inf, None
    for steps in itertools.product((1, 2, 3), repeat=N - 1):
        tau = np.concatenate([[0], np.cumsum(steps)]).astype(int)
        if tau[-1] >= H:
            continue
        v = cost[np.arange(N), tau].sum() - sum(log_d[s - 1] for s in steps)
        if v < best:
            best, best_tau = v, tau
    return best, best_tau


@pytest.mark.parametrize("seed", range(30))
def test_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(1, 7))
    H = int(rng.integers(N, 16))
    cost = rng.exponential(1.0, (N, H))
    d = rng.dirichlet(np.ones(3))
    log_d = np.log(d)
    ref, ref_tau = brute_force(cost, log_d)
    res = viterbi_warp(cost, log_d)
    assert res.neg_log_lik == pytest.approx(ref, rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(res.tau, ref_tau)
    assert res.tau.dtype == np.int64


def test_forbidden_step_and_inf_cells_respected():
    rng = np.random.default_rng(5)
    cost = rng.random((6, 15))
    cost[3, 5:9] = np.inf
    with np.errstate(divide="ignore"):
        log_d = np.log(np.array([0.5, 0.0, 0.5]))  # step 2 forbidden
    ref, ref_tau = brute_force(cost, log_d)
    res = viterbi_warp(cost, log_d)
    assert res.neg_log_lik == pytest.approx(ref)
    np.testing.assert_array_equal(res.tau, ref_tau)
    assert 2 not in np.diff(res.tau)


@pytest.mark.parametrize("seed", range(20))
def test_banded_equals_full_when_band_contains_optimum(seed):
    rng = np.random.default_rng(100 + seed)
    N, H = 6, 15
    cost = rng.exponential(1.0, (N, H))
    log_d = np.log(rng.dirichlet(np.ones(3)))
    ref, ref_tau = brute_force(cost, log_d)
    # a random band of random width that contains the optimal path
    lo = np.maximum(ref_tau - rng.integers(0, 3, N), 0)
    hi = np.minimum(ref_tau + 1 + rng.integers(0, 3, N), H)
    lo[0] = 0
    band = np.stack([lo, hi], 1).astype(np.int64)
    res = viterbi_warp(cost, log_d, band)
    assert res.neg_log_lik == pytest.approx(ref, rel=1e-12)
    np.testing.assert_array_equal(res.tau, ref_tau)
    # the same through the band-only entry point with the costs gathered by hand
    W = int((hi - lo).max())
    cb = np.full((N, W), np.inf)
    for j in range(N):
        cb[j, : hi[j] - lo[j]] = cost[j, lo[j]:hi[j]]
    res2 = viterbi_warp_banded(cb, log_d, lo)
    np.testing.assert_array_equal(res2.tau, ref_tau)
    assert res2.neg_log_lik == pytest.approx(ref, rel=1e-12)


def test_band_restricts_to_best_path_inside():
    """With a band excluding the global optimum, the result is the best path inside the band."""
    rng = np.random.default_rng(7)
    N, H = 5, 13
    cost = rng.exponential(1.0, (N, H))
    log_d = np.log([0.3, 0.4, 0.3])
    band = np.array([[0, 1], [1, 3], [2, 5], [4, 7], [6, 9]], np.int64)
    masked = cost.copy()
    for j, (lo, hi) in enumerate(band):
        masked[j, :lo] = np.inf
        masked[j, hi:] = np.inf
    ref, ref_tau = brute_force(masked, log_d)
    res = viterbi_warp(cost, log_d, band)
    assert res.neg_log_lik == pytest.approx(ref)
    np.testing.assert_array_equal(res.tau, ref_tau)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 60), st.integers(0, 2**31 - 1), st.floats(1.0, 3.0))
def test_tau_properties(N, seed, ratio):
    rng = np.random.default_rng(seed)
    H = max(N, int(ratio * N))
    cost = rng.normal(0.0, 1.0, (N, H)) ** 2
    res = viterbi_warp(cost, np.log(rng.dirichlet(np.ones(3))))
    steps = np.diff(res.tau)
    assert res.tau[0] == 0 and res.tau[-1] < H
    assert np.all((steps >= 1) & (steps <= 3))
    assert np.isfinite(res.neg_log_lik)


def test_infeasible_band_raises():
    cost = np.zeros((4, 20))
    band = np.array([[0, 1], [1, 2], [8, 9], [9, 10]], np.int64)  # jump of 7
    with pytest.raises(ValueError, match="infeasible"):
        viterbi_warp(cost, np.log([1 / 3] * 3), band)
    with pytest.raises(ValueError, match="hidden step 0"):
        viterbi_warp(cost, np.log([1 / 3] * 3), np.array([[1, 3]] * 4, np.int64))
    with pytest.raises(ValueError, match="infeasible"):
        viterbi_warp(np.zeros((10, 5)), np.log([1 / 3] * 3))  # H < N
    with pytest.raises(ValueError, match="NaN"):
        viterbi_warp(np.full((3, 5), np.nan), np.log([1 / 3] * 3))
    with pytest.raises(ValueError, match="log_d"):
        viterbi_warp(np.zeros((3, 5)), np.array([0.1, 0.2, 0.3]))


def test_d_from_tau_counts_by_hand():
    tau = np.array([0, 1, 3, 4, 5, 8, 10])  # steps 1,2,1,1,3,2: three 1s, two 2s, one 3
    np.testing.assert_allclose(d_from_tau(tau, prior_count=0.0), [3 / 6, 2 / 6, 1 / 6])
    np.testing.assert_allclose(d_from_tau(tau, prior_count=1.0), [4 / 9, 3 / 9, 2 / 9])
    np.testing.assert_allclose(d_from_tau(np.array([0]), 1.0), [1 / 3] * 3)
    with pytest.raises(ValueError, match="steps"):
        d_from_tau(np.array([0, 4]))


@pytest.mark.parametrize("seed", range(5))
def test_band_around_contains_previous_and_is_feasible(seed):
    rng = np.random.default_rng(seed)
    N = 40
    tau = np.concatenate([[0], np.cumsum(rng.integers(1, 4, N - 1))]).astype(np.int64)
    H = int(tau[-1]) + 5
    band = band_around(tau, H, 3)
    assert band.dtype == np.int64 and band.shape == (N, 2)
    assert np.all((band[:, 0] <= tau) & (tau < band[:, 1]))
    assert band[0, 0] == 0 and band[0, 1] == 1
    cost = rng.random((N, H))
    res = viterbi_warp(cost, np.log([0.3, 0.4, 0.3]), band)
    assert np.all((band[:, 0] <= res.tau) & (res.tau < band[:, 1]))


@pytest.mark.parametrize("N,H", [(10, 20), (7, 7), (50, 400), (30, 61)])
def test_diagonal_band_feasible(N, H):
    band = band_around(None, H, 0, n=N)  # zero width: the diagonal itself is a valid path
    assert np.all(band[:, 1] - band[:, 0] == 1)
    tau = band[:, 0]
    assert tau[0] == 0 and tau[-1] < H
    assert np.all(np.isin(np.diff(tau), [1, 2, 3]))
    res = viterbi_warp(np.zeros((N, H)), np.log([1 / 3] * 3), band)
    np.testing.assert_array_equal(res.tau, tau)


def test_dtw_path_against_brute_force_recursion():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(6, 2)), rng.normal(size=(8, 2))
    D = ((a[:, None] - b[None]) ** 2).sum(-1)

    def best(i, j):  # cheapest monotone path (0,0)->(i,j), plain recursion
        if i == 0 and j == 0:
            return D[0, 0]
        cands = []
        if i > 0:
            cands.append(best(i - 1, j))
        if j > 0:
            cands.append(best(i, j - 1))
        if i > 0 and j > 0:
            cands.append(best(i - 1, j - 1))
        return D[i, j] + min(cands)

    path, total = dtw_path(a, b)
    assert total == pytest.approx(best(5, 7))
    assert total == pytest.approx(D[path[:, 0], path[:, 1]].sum())
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (5, 7)
    assert np.all(np.diff(path, axis=0) >= 0) and np.all(np.diff(path, axis=0).sum(1) >= 1)
    dtai = pytest.importorskip("dtaidistance.dtw_ndim")
    assert np.sqrt(total) == pytest.approx(dtai.distance(a, b, use_c=False))


@pytest.mark.parametrize("N,M,w", [(9, 12, 2.5), (12, 7, 1.0), (10, 10, 1.0), (6, 15, 4.0)])
def test_dtw_window_against_masked_dynamic_programme(N, M, w):
    rng = np.random.default_rng(N * 100 + M)
    a, b = rng.normal(size=(N, 3)), rng.normal(size=(M, 3))
    D = ((a[:, None] - b[None]) ** 2).sum(-1)
    slope = (M - 1) / (N - 1)
    weff = max(w, slope + 1.0)
    inside = np.abs(np.arange(M)[None, :] - slope * np.arange(N)[:, None]) <= weff
    acc = np.full((N, M), np.inf)
    for i in range(N):  # reference: the textbook recursion with the band as a mask
        for j in range(M):
            if not inside[i, j]:
                continue
            if i == 0 and j == 0:
                acc[i, j] = D[0, 0]
                continue
            prev = [acc[i - 1, j - 1] if i and j else np.inf, acc[i - 1, j] if i else np.inf,
                    acc[i, j - 1] if j else np.inf]
            acc[i, j] = D[i, j] + min(prev)
    path, total = dtw_path(a, b, window=w)
    assert total == pytest.approx(acc[-1, -1])
    assert total == pytest.approx(D[path[:, 0], path[:, 1]].sum())
    assert np.all(inside[path[:, 0], path[:, 1]])


def test_dtw_long_sequences_with_a_narrow_window():
    """18000 × 6500 samples: only the band is stored (an N×M matrix would be ~0.9 GB)."""
    t = np.linspace(0, 60, 18000)
    s = np.linspace(0, 60, 6500)
    path, total = dtw_path(np.sin(t)[:, None], np.sin(s)[:, None], window=20)
    assert tuple(path[-1]) == (17999, 6499)
    assert total < 1.0  # the same curve sampled twice: near-zero cost
