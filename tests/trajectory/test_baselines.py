"""Baselines: quaternion averaging against SciPy, time-index mean and DBA on known cases."""

import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerobat.trajectory import baselines as B


def _traj(t, phase=0.0):
    """A flip-like trajectory sampled at times t: circle in the north-down plane, pitch 2π."""
    T = len(t)
    x = np.zeros((T, 13))
    w = 2 * np.pi / t[-1]
    x[:, 0] = 3 * np.sin(w * t + phase)
    x[:, 2] = -20 + 3 * np.cos(w * t + phase)
    x[:, 3:7] = Rotation.from_rotvec(np.outer(w * t + phase, [0, 1, 0])).as_quat(
        scalar_first=True)
    x[:, 7] = 3 * w * np.cos(w * t + phase)
    x[:, 9] = -3 * w * np.sin(w * t + phase)
    x[:, 11] = w
    u = np.column_stack([np.sin(w * t), np.cos(w * t), 0 * t, 0.25 + 0 * t])
    return x, u


def test_quat_mean_matches_scipy_and_is_sign_invariant():
    rng = np.random.default_rng(0)
    base = Rotation.from_rotvec([0.3, -1.0, 2.0])
    rots = base * Rotation.from_rotvec(0.2 * rng.normal(size=(7, 3)))
    Q = rots.as_quat(scalar_first=True)
    Q[::2] *= -1
    q = B.quat_mean(Q)
    ref = rots.mean().as_quat(scalar_first=True)
    assert abs(np.dot(q, ref)) == pytest.approx(1.0, abs=1e-12)


def test_rotmat_to_quat_matches_scipy_also_for_perturbed_matrices():
    rng = np.random.default_rng(1)
    R = Rotation.random(20, random_state=2).as_matrix()
    q = B.rotmat_to_quat_batch(R)
    ref = Rotation.from_matrix(R).as_quat(scalar_first=True)
    np.testing.assert_allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(B.quat_to_rotmat_batch(q), R, atol=1e-12)
    Rn = R + 0.05 * rng.normal(size=R.shape)  # nearest rotation (Frobenius) of a noisy matrix
    q = B.rotmat_to_quat_batch(Rn)
    U, _, Vt = np.linalg.svd(Rn)
    D = np.ones((20, 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    ref = Rotation.from_matrix((U * D[:, None, :]) @ Vt).as_quat(scalar_first=True)
    np.testing.assert_allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-10)


def test_time_index_mean_of_time_scaled_copies_and_by_hand():
    t1 = np.linspace(0, 4, 201)
    t2 = np.linspace(0, 6, 301)
    x1, u1 = _traj(t1)
    x2, u2 = _traj(t2)
    m = B.time_index_mean([B.Candidate(t1, x1, u1), B.Candidate(t2, x2, u2)])
    assert m.x.shape == (251, 13) and m.t[-1] == pytest.approx(5.0)
    ref, _ = _traj(np.linspace(0, 5, 251))
    # same normalised-time path: positions and attitudes coincide (rates differ by scale)
    np.testing.assert_allclose(m.x[:, 0:3], ref[:, 0:3], atol=2e-3)
    np.testing.assert_allclose(np.abs(np.sum(m.x[:, 3:7] * ref[:, 3:7], 1)), 1, atol=1e-5)
    # by hand: two equal-length demos, positions averaged, rotations ±a about z -> identity
    t = np.linspace(0, 1, 5)
    xa = np.zeros((5, 13))
    xb = np.zeros((5, 13))
    xa[:, 0], xb[:, 0] = 1.0, 3.0
    xa[:, 3:7] = Rotation.from_rotvec([0, 0, 0.4]).as_quat(scalar_first=True)
    xb[:, 3:7] = -Rotation.from_rotvec([0, 0, -0.4]).as_quat(scalar_first=True)
    m = B.time_index_mean([B.Candidate(t, xa, np.zeros((5, 4))),
                           B.Candidate(t, xb, np.ones((5, 4)))])
    np.testing.assert_allclose(m.x[:, 0], 2.0)
    np.testing.assert_allclose(np.abs(m.x[:, 3]), 1.0, atol=1e-12)
    np.testing.assert_allclose(m.u, 0.5)


def test_best_single_picks_lowest_score():
    t = np.linspace(0, 1, 4)
    cs = [B.Candidate(t, np.tile(np.r_[k, 0, 0, 1.0, np.zeros(9)], (4, 1)), np.zeros((4, 4)))
          for k in (3.0, 1.0, 2.0)]
    c, k, s = B.best_single(cs, lambda c: abs(c.x[0, 0]))
    assert k == 1 and s == [3.0, 1.0, 2.0] and c is cs[1]
    with pytest.raises(ValueError, match="at least"):
        B.best_single([], lambda c: 0.0)


def test_dba_of_one_is_itself_and_warped_copies_recover_the_base():
    pytest.importorskip("dtaidistance")
    t = np.linspace(0, 4, 161)
    x, u = _traj(t)
    one = B.dba([B.Candidate(t, x, u)])
    np.testing.assert_allclose(one.x[:, 0:3], x[:, 0:3], atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(one.x[:, 3:7] * x[:, 3:7], 1)), 1, atol=1e-9)
    np.testing.assert_allclose(one.u, u, atol=1e-9)
    # time-warped copies of the same path: DBA stays on the path, the naive mean leaves it
    rng = np.random.default_rng(4)
    cands = []
    for k in range(4):
        s = np.linspace(0, 1, 161 + 20 * k)
        warp = s + 0.08 * np.sin(2 * np.pi * s) * rng.uniform(-1, 1)
        xk, uk = _traj(warp * 4.0)
        cands.append(B.Candidate(s * 4.0, xk, uk))
    bary = B.dba(cands)
    naive = B.time_index_mean(cands)

    def off_path(xx):  # distance of positions from the circle of radius 3 about (0, -20)
        r = np.hypot(xx[:, 0], xx[:, 2] + 20)
        return np.max(np.abs(r - 3.0))

    assert off_path(bary.x) < 0.05
    assert off_path(naive.x) > 2 * off_path(bary.x)
    assert bary.t[-1] == pytest.approx(np.mean([c.t[-1] for c in cands]))


def test_dba_missing_dependency_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "dtaidistance", None)
    t = np.linspace(0, 1, 10)
    x, u = _traj(t)
    with pytest.raises(ImportError, match="dtaidistance"):
        B.dba([B.Candidate(t, x, u)])


def test_dba_unequal_lengths_longer_than_barycenter_runs_and_window_is_refused():
    """The loop benchmark's lengths (161–180 samples, barycenter 171): dtaidistance's C DBA
    aborted with a heap error when given a window; the default (no window) must run and stay
    on the path, an explicit window with the C code is refused with a message."""
    pytest.importorskip("dtaidistance")
    rng = np.random.default_rng(7)
    cands = []
    for n in (176, 161, 173, 180, 167):
        s = np.linspace(0, 1, n)
        warp = s + 0.05 * np.sin(2 * np.pi * s) * rng.uniform(-1, 1)
        xk, uk = _traj(warp * 4.0)
        cands.append(B.Candidate(s * 4.0, xk, uk))
    bary = B.dba(cands)
    assert len(bary.t) == 171
    r = np.hypot(bary.x[:, 0], bary.x[:, 2] + 20)
    assert np.max(np.abs(r - 3.0)) < 0.05
    with pytest.raises(ValueError, match="window"):
        B.dba(cands, window=40)
