"""Receding-horizon loop against the crude model as a plant (not the world simulator)."""

import numpy as np

from aerobat.control.examples import flip_reference, heli_tracking_cost
from aerobat.control.problem import crude_helicopter
from aerobat.control.receding import (
    RecedingHorizonConfig,
    RecedingHorizonController,
    run_closed_loop,
)
from aerobat.geometry import quat_distance
from aerobat.model.crude_dynamics import CrudeModelParams, crude_step
from aerobat.plant import ExitStatus, Plant, StepResult


class CrudePlant:
    """The crude model with a constant unmodelled acceleration, integrated finely."""

    def __init__(self, params, bias, substeps=5):
        self.params, self.bias, self.substeps = params, np.asarray(bias, float), substeps
        self._t = 0.0
        self._x = None
        self._events = ()
        self.nan_at = None

    @property
    def time(self):
        return self._t

    @property
    def status(self):
        return ExitStatus.OK

    @property
    def events(self):
        return self._events

    def reset(self, x0=None, seed=None):
        self._x = np.array(x0, float)
        self._t = 0.0

    def state_estimate(self):
        if self.nan_at is not None and self._t >= self.nan_at:
            return np.full(13, np.nan)
        return self._x.copy()

    def step(self, u, duration):
        h = duration / self.substeps
        for _ in range(self.substeps):
            self._x = crude_step(self._x, u, self.params, h, self.bias)
        self._t += duration
        return StepResult(self._t, ExitStatus.OK)


def _setup(duration=4.0):
    cfg = RecedingHorizonConfig(rate_hz=20.0, horizon_s=1.0, iterations_per_tick=1)
    xr, ur = flip_reference(duration, cfg.dt, flip_start_s=1.0, flip_duration_s=1.5)
    target = heli_tracking_cost(xr, ur)
    dyn = crude_helicopter(dt=cfg.dt, horizon=len(ur))
    ctl = RecedingHorizonController(dyn, target, cfg, -np.ones(4), np.ones(4))
    return ctl, xr


def test_plant_satisfies_protocol():
    assert isinstance(CrudePlant(CrudeModelParams(), np.zeros(6)), Plant)


def test_closed_loop_flip_tracks_with_model_mismatch():
    ctl, xr = _setup()
    plant = CrudePlant(CrudeModelParams(A_x=-0.4, C_2=27.0), [0.3, -0.2, 0.5, 0.0, 0.4, -0.1])
    xs, us, infos, _ = run_closed_loop(ctl, plant, 70, x0=xr[0])
    assert np.all(np.abs(us) <= 1.0 + 1e-12)
    assert all(i.iterations >= 1 for i in infos[1:])
    assert not any(i.fallback for i in infos)
    att = [quat_distance(xs[k, 3:7], xr[k, 3:7]) for k in range(len(xs))]
    pos = np.linalg.norm(xs[:, :3] - xr[: len(xs), :3], axis=1)
    assert max(att) < 1.0  # rad, during a 360° flip under mismatch
    assert att[-1] < 0.15  # back on the reference after the flip
    assert pos.max() < 1.5  # m
    # without feedback (open loop reference sticks) the same plant goes far off
    from aerobat.model.crude_dynamics import crude_rollout

    open_loop = crude_rollout(xr[0], np.tile(ctl.target.u_ref[0], (70, 1)), plant.params,
                              ctl.cfg.dt, np.tile(plant.bias, (70, 1)))
    assert np.linalg.norm(open_loop[-1, :3]) > pos[-1]


def test_fallback_on_nonfinite_estimate_is_logged():
    ctl, xr = _setup()
    plant = CrudePlant(CrudeModelParams(), np.zeros(6))
    plant.reset(xr[0])
    ctl.reset()
    ctl.tick(plant.state_estimate())
    u0 = ctl.policy(plant.state_estimate())
    info = ctl.tick(np.full(13, np.nan), t=0.05)
    assert info.fallback
    assert ctl.events and ctl.events[-1].kind == "fallback"
    u = ctl.policy(xr[0])
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 1.0)
    assert u0.shape == (4,)


def test_reference_state_is_the_tracked_row_and_follows_a_retarget():
    ctl, _ = _setup(duration=1.0)
    target = ctl.target
    N = target.horizon
    np.testing.assert_array_equal(ctl.reference_state(3), target.x_ref[3])
    np.testing.assert_array_equal(ctl.reference_state(N + 10 ** 6), target.x_ref[N])
    np.testing.assert_array_equal(ctl.reference_state(-5), target.x_ref[0])
    xh = np.zeros(target.x_ref.shape[1])
    xh[3] = 1.0
    ctl.retarget(5, xh, np.zeros(4))
    np.testing.assert_array_equal(ctl.reference_state(4), target.x_ref[4])
    np.testing.assert_array_equal(ctl.reference_state(7), xh)
    ctl.reference_state(7)[0] = 99.0  # (a copy)
    assert ctl.reference_state(7)[0] == 0.0
