"""LearnedTrajectory: NPZ round trip, validation errors, atomic write, f_t = f + β_t."""

import json
import os

import numpy as np
import pytest

from aerobat.control.problem import crude_helicopter
from aerobat.geometry import hover_state
from aerobat.model.crude_dynamics import CrudeModelParams, crude_jacobians, crude_step
from aerobat.trajectory.learned import (
    FORMAT,
    LearnedFileError,
    LearnedTrajectory,
    load,
    save,
)


def _lt(rng=None, H=30, M=2):
    rng = rng or np.random.default_rng(0)
    x = np.tile(hover_state((0, 0, -10)), (H, 1))
    x[:, 0:3] += rng.normal(size=(H, 3))
    q = rng.normal(size=(H, 4))
    x[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    taus, dx, du, db, dtt = [], [], [], [], []
    for k in range(M):
        N = 12 + k
        tau = np.concatenate([[0], np.cumsum(rng.integers(1, 3, size=N - 1))]).astype(np.int64)
        taus.append(tau)
        xx = x[tau].copy()
        xx[3] = np.nan                       # a masked sample survives the round trip
        dx.append(xx)
        du.append(rng.uniform(-1, 1, size=(N, 4)))
        db.append(rng.normal(size=(N, 6)))
        dtt.append(np.arange(N) * 0.02)
    return LearnedTrajectory(
        t=np.arange(H) * 0.01, x=x, u=rng.uniform(-1, 1, (H, 4)), bias=rng.normal(size=(H, 6)),
        bias_feasible=rng.normal(size=(H, 6)),
        std=rng.uniform(0.01, 1, (H, 22)), drift=rng.normal(size=(M, H, 3)),
        params=CrudeModelParams().to_array(), dt=0.01, taus=taus,
        d=np.array([[0.2, 0.7, 0.1]] * M), weights=np.ones(M), demo_t=dtt, demo_x=dx,
        demo_u=du, demo_b=db, names=[f"d{k}.npz" for k in range(M)],
        obs_var=np.ones(22), proc_var=np.ones(22), drift_walk_var=np.ones(3),
        loglik=np.array([-10.0, -5.0]), changed=np.array([3], np.int64), iterations=1,
        converged=True, messages=["hello"], options={"rate_hz": 50.0},
        priors=[{"prior": "in place", "t_start": 0.0, "t_end": 1.0, "std": 0.3, "label": ""}])


def _eq(a, b):
    for f in ("t", "x", "u", "bias", "bias_feasible", "std", "drift", "params", "d", "weights",
              "obs_var", "proc_var", "drift_walk_var", "loglik", "changed"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    for f in ("taus", "demo_t", "demo_x", "demo_u", "demo_b"):
        for u, v in zip(getattr(a, f), getattr(b, f), strict=True):
            np.testing.assert_array_equal(u, v)
    for f in ("dt", "names", "iterations", "converged", "messages", "options", "priors"):
        assert getattr(a, f) == getattr(b, f)


def test_round_trip(tmp_path):
    lt = _lt()
    p = save(lt, tmp_path / "traj.npz")
    back = load(p)
    _eq(lt, back)
    with np.load(p, allow_pickle=False) as z:
        assert str(z["format"]) == FORMAT


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    np.savez(dst, **d)
    return dst


@pytest.mark.parametrize("changes,field", [
    ({"bogus": np.zeros(2)}, "bogus"),
    ({"bias": None}, "bias"),
    ({"format": np.array("aerobat.learned_trajectory/0")}, "format"),
    ({"x": np.zeros((30, 12))}, "x"),
    ({"u": np.full((30, 4), np.nan)}, "u"),
    ({"d": np.array([[0.5, 0.6, 0.1]] * 2)}, "d"),
    ({"tau": np.arange(25, dtype=np.int64) * 4}, "tau"),
    ({"offsets": np.array([0, 25], np.int64)}, "offsets"),
    ({"meta": np.array("{not json")}, "meta"),
    ({"loglik": np.zeros(2, np.float32)}, "loglik"),
])
def test_validation_errors_name_file_and_field(tmp_path, changes, field):
    good = save(_lt(), tmp_path / "good.npz")
    bad = _rewrite(good, tmp_path / "bad.npz", **changes)
    with pytest.raises(LearnedFileError) as ei:
        load(bad)
    msg = str(ei.value)
    assert "\n" not in msg and str(bad) in msg and repr(field) in msg, msg


def test_non_unit_quaternion_and_missing_file(tmp_path):
    good = save(_lt(), tmp_path / "good.npz")
    with np.load(good) as z:
        x = z["x"].copy()
    x[5, 3:7] *= 1.1
    with pytest.raises(LearnedFileError, match="'x': quaternions"):
        load(_rewrite(good, tmp_path / "bad.npz", x=x))
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "nope.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(LearnedFileError, match="junk.npz"):
        load(tmp_path / "junk.npz")


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    lt = _lt()
    target = tmp_path / "t.npz"
    save(lt, target)
    before = target.read_bytes()
    object.__setattr__(lt, "messages", [float("nan")])  # not JSON-serialisable (NaN)
    with pytest.raises(ValueError):
        save(lt, target)
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["t.npz"]


def test_time_varying_model_is_crude_plus_bias():
    lt = _lt()
    np.testing.assert_array_equal(lt.model().bias, lt.bias_feasible)
    f = lt.model(feasible=False)
    p = CrudeModelParams()
    rng = np.random.default_rng(1)
    for t in (0, 7, 29):
        x = lt.x[t]
        u = rng.uniform(-0.5, 0.5, 4)
        np.testing.assert_allclose(f.step(t, x, u), crude_step(x, u, p, 0.01, lt.bias[t]))
        A, B = f.jacobians(t, x, u)
        A0, B0 = crude_jacobians(x, u, p, 0.01, lt.bias[t])
        np.testing.assert_allclose(A, A0)
        np.testing.assert_allclose(B, B0)
        # the bias really enters: a different β changes the step
        assert not np.allclose(f.step(t, x, u), crude_step(x, u, p, 0.01))
    dyn = f.dynamics()
    ref = crude_helicopter(p, 0.01, lt.bias)
    np.testing.assert_array_equal(dyn.tv, ref.tv)
    np.testing.assert_array_equal(dyn.params, ref.params)
    us = rng.uniform(-0.2, 0.2, (5, 4))
    xs = f.rollout(lt.x[0], us)
    x = lt.x[0]
    for k in range(5):
        x = crude_step(x, us[k], p, 0.01, lt.bias[k])
    np.testing.assert_allclose(xs[-1], x)


def test_resampled_for_the_controller_grid():
    lt = _lt()
    t, x, u, b = lt.resampled(20.0)
    np.testing.assert_array_equal(t, lt.t[::5])
    np.testing.assert_array_equal(b, lt.bias[::5])
    assert lt.controller_model(20.0).dt == 0.05
    np.testing.assert_array_equal(lt.controller_model(20.0, feasible=False).bias, b)
    # the feasible controller model reproduces the resampled trajectory's v and ω exactly
    fm = lt.controller_model(20.0)
    for k in range(len(t) - 1):
        nxt = crude_step(x[k], u[k], CrudeModelParams(), 0.05, fm.bias[k])
        np.testing.assert_allclose(nxt[7:13], x[k + 1, 7:13], atol=1e-9)
    with pytest.raises(ValueError, match="rate_hz"):
        lt.resampled(30.0)


def test_aligned_removes_drift():
    lt = _lt()
    th, x, _ = lt.aligned(1)
    np.testing.assert_allclose(th, lt.taus[1] * lt.dt)
    ok = np.isfinite(x[:, 0])
    np.testing.assert_allclose(x[ok, 0:3], lt.demo_x[1][ok, 0:3] - lt.drift[1, lt.taus[1]][ok])


def test_container_rejects_bad_fields():
    lt = _lt()
    with pytest.raises(LearnedFileError, match="'tau'"):
        LearnedTrajectory(**{**lt.__dict__, "taus": [lt.taus[0]], "demo_t": lt.demo_t[:1]})
    with pytest.raises(LearnedFileError, match="'std'"):
        LearnedTrajectory(**{**lt.__dict__, "std": np.ones((30, 21))})
    json.dumps(lt.options)


def test_aligned_biases_average_each_demonstrations_samples_per_hidden_step():
    import dataclasses

    lt = _lt()
    taus = lt.taus  # steps of 1-2: some hidden steps get no sample
    db = [b.copy() for b in lt.demo_b]
    db[1][2, 4] = np.nan  # a missing sample on one axis only
    lt = dataclasses.replace(lt, demo_b=db)
    got = lt.aligned_biases()
    assert got.shape == (2, lt.t.size, 6)
    for k in range(2):  # brute force: every (step, axis) from the samples that land there
        for h in range(lt.t.size):
            for j in range(6):
                v = [db[k][i, j] for i in range(len(taus[k]))
                     if taus[k][i] == h and np.isfinite(db[k][i, j])]
                if v:
                    assert got[k, h, j] == pytest.approx(np.mean(v))
                else:
                    assert np.isnan(got[k, h, j])
    assert np.isnan(got[1, taus[1][2], 4]) and np.isfinite(got[1, taus[1][2], 3])
    assert np.isnan(got[0, :, 0]).any()  # a skipped step
