"""Rollout tests: exit events, NaN handling, batch == sequential."""

from __future__ import annotations

import numpy as np
import pytest

from aerobat.sim import params as P
from aerobat.sim.rollout import (
    Envelope,
    ExitStatus,
    batch_rollout,
    rollout,
)
from aerobat.sim.state import NX, full_state
from aerobat.sim.trim import trim_hover

VACUUM = P.XCELL60.replace(aero_on=0.0)


@pytest.fixture(scope="module")
def hover():
    return trim_hover()


def test_hover_trim_stays_put(hover):
    r = rollout(hover.x_full, np.tile(hover.u, (500, 1)))
    assert r.status == ExitStatus.OK and r.end_step == 500
    assert np.max(np.abs(r.x[:, :3])) < 1e-6
    assert r.x.shape == (501, 13) and r.x_full.shape == (501, NX) and r.t[-1] == 5.0
    assert r.end_time == 5.0


def test_drop_onto_ground_crashes_at_free_fall_time():
    h = 10.0
    x0 = full_state(omega_rotor=0.0)
    x0[2] = -h
    env = Envelope(ground_z=0.0)
    dt = 0.01
    r = rollout(x0, np.zeros((300, 4)), airframe=VACUUM, dt=dt, envelope=env)
    t_hit = np.sqrt(2 * h / VACUUM.gravity)  # closed form
    assert r.status == ExitStatus.CRASHED
    assert r.end_step == int(np.ceil(t_hit / dt))
    assert r.x[r.end_step, 2] >= 0.0 > r.x[r.end_step - 1, 2]
    assert np.all(np.isnan(r.x_full[r.end_step + 1:]))
    assert abs(r.end_time - r.end_step * dt) < 1e-12


def test_fly_out_of_box_and_overspeed_and_overrate():
    x0 = full_state(omega_rotor=0.0)
    x0[7] = 10.0  # 10 m/s north, vacuum: x = 10 t
    env = Envelope(half_size=(5.05, 1e3, 1e3))
    r = rollout(x0, np.zeros((200, 4)), airframe=VACUUM, envelope=env)
    assert r.status == ExitStatus.OUT_OF_BOUNDS and r.end_step == 51  # 5.05 m at t = 0.505 s
    r = rollout(x0, np.zeros((200, 4)), airframe=VACUUM, envelope=Envelope(max_distance=2.0))
    assert r.status == ExitStatus.OUT_OF_BOUNDS
    assert abs(np.linalg.norm(r.x[r.end_step, :3]) - 2.0) < 0.2
    r = rollout(x0, np.zeros((200, 4)), airframe=VACUUM, envelope=Envelope(max_speed=10.5))
    # speed sqrt(100 + (g t)^2) exceeds 10.5 when g t > sqrt(10.25)
    assert r.status == ExitStatus.OUT_OF_BOUNDS
    assert r.end_step == int(np.ceil(np.sqrt(10.5**2 - 100) / VACUUM.gravity / 0.01))
    x1 = full_state()
    x1[12] = 31.0
    r = rollout(x1, np.zeros((5, 4)), airframe=VACUUM)
    assert r.status == ExitStatus.OUT_OF_BOUNDS and r.end_step == 0


def test_nan_injection(hover):
    U = np.tile(hover.u, (100, 1))
    U[37, 2] = np.nan
    r = rollout(hover.x_full, U)
    assert r.status == ExitStatus.NON_FINITE and r.end_step == 37
    assert np.all(np.isfinite(r.x_full[:38])) and np.all(np.isnan(r.x_full[38:]))
    W = np.zeros((100, 3))
    W[5, 0] = np.inf
    r = rollout(hover.x_full, np.tile(hover.u, (100, 1)), wind=W)
    assert r.status == ExitStatus.NON_FINITE and r.end_step == 5
    x0 = hover.x_full.copy()
    x0[20] = np.nan
    r = rollout(x0, np.tile(hover.u, (10, 1)))
    assert r.status == ExitStatus.NON_FINITE and r.end_step == 0
    # a blow-up inside the dynamics is caught too (absurd parameters)
    bad = P.pack(P.XCELL60)
    bad[P.P_IXX] = 1e-300
    r = rollout(hover.x_full, np.tile(hover.u + [0.3, 0, 0, 0], (100, 1)), airframe=bad,
                envelope=Envelope(max_rate=np.inf, max_speed=np.inf))
    assert r.status == ExitStatus.NON_FINITE


def test_batch_equals_sequential_bit_for_bit(hover):
    rng = np.random.default_rng(3)
    N, T = 6, 300
    XF0 = np.tile(hover.x_full, (N, 1))
    XF0[:, 7:10] += rng.normal(0, 1, (N, 3))
    U = np.clip(hover.u + rng.normal(0, 0.3, (N, T, 4)), -1, 1)
    W = rng.normal(0, 2, (N, T, 3))
    U[2, 100, 0] = np.nan  # one helicopter stops early
    env = Envelope(ground_z=5.0, max_rate=8.0)
    b = batch_rollout(XF0, U, W, dt=0.01, substeps=2, envelope=env)
    assert b.x_full.shape == (N, T + 1, NX) and b.status[2] == ExitStatus.NON_FINITE
    for i in range(N):
        r = rollout(XF0[i], U[i], W[i], dt=0.01, substeps=2, envelope=env)
        assert np.array_equal(r.x_full, b.x_full[i], equal_nan=True)
        assert r.status == b.status[i] and r.end_step == b.end_step[i]
        assert r.end_time == b.end_time[i]


def test_substeps_converge(hover):
    t = np.arange(200) * 0.01
    U = hover.u + 0.1 * np.stack([np.sin(2 * t), np.sin(3 * t), np.sin(t), 0 * t], axis=1)
    a = rollout(hover.x_full, U, substeps=1).x_full[-1]
    b = rollout(hover.x_full, U, substeps=4).x_full[-1]
    assert np.max(np.abs(a - b) / np.maximum(1, np.abs(b))) < 1e-5


def test_bad_inputs_raise_value_error(hover):
    with pytest.raises(ValueError):
        rollout(hover.x_full[:13], np.zeros((3, 4)))
    with pytest.raises(ValueError):
        rollout(hover.x_full, np.zeros((3, 3)))
    with pytest.raises(ValueError):
        rollout(hover.x_full, np.zeros((3, 4)), wind=np.zeros((2, 3)))
    with pytest.raises(ValueError):
        rollout(hover.x_full, np.zeros((3, 4)), dt=0.0)
    with pytest.raises(ValueError):
        rollout(hover.x_full, np.zeros((3, 4)), substeps=0)
    with pytest.raises(ValueError):
        batch_rollout(hover.x_full[None], np.zeros((2, 3, 4)))
    with pytest.raises(ValueError):
        Envelope(half_size=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError):
        P.Airframe(mass=-1.0)
