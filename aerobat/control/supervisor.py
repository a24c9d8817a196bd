"""Flight supervisor: estimate validity, dead reckoning and actuator-fault detection.

Runs beside a :class:`~aerobat.control.receding.RecedingHorizonController` in the flight
loop (:func:`aerobat.experiments.autonomous.fly`); it sees only what the controller sees
(the state estimate and the sticks sent) and the controller's own model. Every tick:

1. **Estimate check** (:meth:`FlightSupervisor.assess`). The estimate is *valid* when it
   is finite and within the innovation gate of the controller's one-tick prediction
   x̂⁻ = f(x_{k−1}, u_{k−1}) (the state used last tick under the stick sent, with the
   time-varying model and the disturbance estimate as planned): ‖p − p̂⁻‖ ≤ ``gate_pos_m``
   and the attitude angle between them ≤ ``gate_att_rad``. An invalid estimate starts a
   *hold*: the controller does not re-solve; it flies its last valid policy on the
   dead-reckoned state x̂⁻ (its model chained from the last valid estimate), event
   ``"estimate_invalid"`` (non-finite) or ``"estimate_rejected"`` (outside the gate).
   A valid estimate during a hold ends it (``"estimate_recovered"``). A hold longer than
   ``hold_s`` ends either by *re-anchoring* -- the last ``consistent_ticks`` raw
   estimates are finite and each within the gate of the prediction from the previous
   raw one (a self-consistent estimate that jumped, e.g. a camera re-registration): it
   is accepted and the controller re-plans cold from it (``"estimate_reanchored"``) --
   or by an abort with cause (``"estimate_lost"``).
2. **Actuator check** (:meth:`FlightSupervisor.after_tick`, valid ticks only): the
   model's one-step prediction error on each stick's axis -- r = (ω − ω̂⁻)/dt (rad/s²,
   body roll / pitch / yaw for channels 0–2) and the body-z acceleration error (m/s²,
   channel 3), the disturbance estimate included -- is regressed, by exponentially
   weighted least squares over ``actuator_window_s``, on the last three sticks sent on
   that channel and a constant: r ≈ a₁u_{k−1} + a₂u_{k−2} + a₃u_{k−3} + b. The
   *gain loss* θ = −(a₁ + a₂ + a₃)/C (C the model's stick gain, C_1..C_4) is 0 when
   the axis responds as the model says (however the servo and rotor lags spread the
   response over the three ticks) and 1 when the stick has no effect (a stuck servo:
   the residual is then −C·u). When θ's lower 2σ bound stays above ``actuator_loss``
   for ``actuator_hold_s`` on a tested channel: ``"actuator_fault_suspected"``, and
   the flight loop recovers to hover (a hover target at the estimated position,
   :meth:`RecedingHorizonController.retarget`). A slowed servo keeps its static gain,
   so this test does not see it (by design: it flags lost authority, not bandwidth).

Thresholds are measured on fault-free flights (docs/control.md, "Faults and fallbacks").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerobat.plant import Event

__all__ = ["SupervisorConfig", "FlightSupervisor", "Assessment"]


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of :class:`FlightSupervisor` (module docstring); SI units.

    ``gate_pos_m`` m and ``gate_att_rad`` rad: innovation gate on the estimate against
    the one-tick prediction; ``hold_s`` s: longest dead-reckoning hold; ``consistent_ticks``
    raw estimates needed to re-anchor; ``actuator_loss`` (fraction of the model's stick
    gain lost; inf disables), ``actuator_window_s`` s, ``actuator_hold_s`` s and
    ``actuator_channels`` (stick channels tested): the actuator-fault test (module
    docstring). By default the two cyclics only. The tail is not tested: its stick
    commands the heading-hold gyro, whose saturation in aggressive flight looks like a
    stuck servo to the test. Nor is the collective: in the robustness campaign (8 m/s
    wind, moderate turbulence) it raised false alarms in 5 of 20 airshows (lower bounds
    0.57–0.72), each of which ended the show in a recovery hover 60 m RMS from the
    intent, while with a truly stuck collective the recovery hover cannot be held either
    (3 of 3 flips aborted after it): the test cost flights and saved none.
    """

    gate_pos_m: float = 2.0
    gate_att_rad: float = 0.5
    hold_s: float = 0.5
    consistent_ticks: int = 5
    actuator_loss: float = 0.55
    actuator_window_s: float = 1.0
    actuator_hold_s: float = 0.5
    actuator_channels: tuple = (0, 1)

    def __post_init__(self) -> None:
        for name in ("gate_pos_m", "gate_att_rad", "hold_s", "actuator_window_s",
                     "actuator_hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SupervisorConfig.{name}: {v!r} must be > 0")
        if not (isinstance(self.consistent_ticks, int) and self.consistent_ticks >= 1):
            raise ValueError(f"SupervisorConfig.consistent_ticks: {self.consistent_ticks!r} "
                             "must be an integer >= 1")
        if not self.actuator_loss > 0:
            raise ValueError(f"SupervisorConfig.actuator_loss: {self.actuator_loss!r} must be "
                             "> 0 (inf: no actuator test)")


@dataclass(frozen=True)
class Assessment:
    """What to do this tick: ``action`` "solve" (a valid estimate: re-solve from ``x``),
    "hold" (fly the last policy on the dead-reckoned ``x``), "reanchor" (accept ``x`` and
    re-plan cold) or "abort" (``cause``)."""

    action: str
    x: np.ndarray
    cause: str = ""


def _angle(qa: np.ndarray, qb: np.ndarray) -> float:
    c = abs(float(np.dot(qa, qb)))
    return 2.0 * math.acos(min(1.0, c))


class FlightSupervisor:
    """Estimate gate, dead-reckoning hold and actuator-fault test (module docstring).

    ``predict(x, u, index)`` -> next state (nx,): the controller's model over one period
    (e.g. :meth:`RecedingHorizonController.predict`); ``dt`` the control period s. States
    are the controller's (13 or more; the first 13 the rigid body). ``events`` collects
    what happened; ``history`` per tick (t, Δp m, Δθ rad, e_ang rad/s²) of valid ticks
    (the measurements the thresholds were chosen from).
    """

    def __init__(self, predict, dt: float, gains, config: SupervisorConfig | None = None):
        self.cfg = config or SupervisorConfig()
        self.gains = np.asarray(gains, float)
        if self.gains.shape != (4,) or not np.all(np.isfinite(self.gains) & (self.gains != 0)):
            raise ValueError(f"gains: expected 4 finite non-zero stick gains, got {gains!r}")
        self._predict = predict
        self.dt = float(dt)
        self.events: list[Event] = []
        self.history: list[tuple[float, float, float, float]] = []
        self._pred = None  # prediction of this tick's state from the last one used
        self._raw_pred = None  # ... from the last raw estimate (self-consistency)
        self._hold_t0 = None
        self._consistent = 0
        self._n_ms = 0
        self._above_t0 = None
        self._u_hist: list[np.ndarray] = []
        n = _LAGS + 1
        self._A = np.zeros((4, n, n))
        self._b = np.zeros((4, n))
        self._rr = np.zeros(4)
        self._w = np.zeros(4)
        self.actuator_suspected = False

    @property
    def holding(self) -> bool:
        return self._hold_t0 is not None

    def _gate(self, x: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
        return (float(np.linalg.norm(x[0:3] - ref[0:3])), _angle(x[3:7], ref[3:7]))

    def assess(self, x_raw: np.ndarray, t: float) -> Assessment:
        """Check the raw estimate ``x_raw`` (13,) at time ``t`` s (module docstring, step
        1); ``Assessment.x`` is a 13-state."""
        c = self.cfg
        finite = bool(np.all(np.isfinite(x_raw)))
        # self-consistency of the raw stream (prediction from the previous raw estimate)
        rp = self._raw_pred
        if finite and rp is not None:
            dp, da = self._gate(x_raw, rp)
            ok_raw = dp <= c.gate_pos_m and da <= c.gate_att_rad
            self._consistent = self._consistent + 1 if ok_raw else 0
        else:
            self._consistent = 0
        pred = self._pred
        if finite and pred is not None:
            dp, da = self._gate(x_raw, pred)
            ok = dp <= c.gate_pos_m and da <= c.gate_att_rad
        else:
            dp = da = math.nan
            ok = finite
        if ok:
            if self.holding:
                self.events.append(Event(t, "estimate_recovered", (
                    f"estimate valid again after {t - self._hold_t0:.2f} s of dead "
                    f"reckoning ({dp:.2f} m, {da:.2f} rad from the prediction)")))
                self._hold_t0 = None
            return Assessment("solve", np.array(x_raw, float))
        if not self.holding:
            self._hold_t0 = t
            if not finite:
                self.events.append(Event(t, "estimate_invalid", "non-finite state estimate; "
                                         "holding the last policy on the dead-reckoned "
                                         "state"))
            else:
                self.events.append(Event(t, "estimate_rejected", (
                    f"estimate {dp:.2f} m / {da:.2f} rad from the one-tick prediction "
                    f"(gate {c.gate_pos_m:g} m / {c.gate_att_rad:g} rad); holding the last "
                    "policy on the dead-reckoned state")))
        if pred is None:  # nothing to dead-reckon from (the very first tick)
            cause = f"no valid state estimate at the start (t={t:.2f} s)"
            self.events.append(Event(t, "estimate_lost", cause))
            return Assessment("abort", np.array(x_raw, float), cause)
        held = t - self._hold_t0
        if held > c.hold_s + 1e-9:
            if finite and self._consistent >= c.consistent_ticks:
                self.events.append(Event(t, "estimate_reanchored", (
                    f"estimate self-consistent for {self._consistent} ticks but {dp:.2f} m "
                    f"/ {da:.2f} rad from the dead-reckoned state after {held:.2f} s: "
                    "accepted, re-planning from it")))
                self._hold_t0 = None
                self._n_ms = 0
                self._above_t0 = None
                return Assessment("reanchor", np.array(x_raw, float))
            cause = (f"estimate lost: {'non-finite' if not finite else 'inconsistent'} for "
                     f"{held:.2f} s (> hold {c.hold_s:g} s) at t={t:.2f} s")
            self.events.append(Event(t, "estimate_lost", cause))
            return Assessment("abort", pred[:13].copy(), cause)
        return Assessment("hold", pred[:13].copy())

    def after_tick(self, x_used: np.ndarray, x_raw: np.ndarray | None, u: np.ndarray,
                   index: int, t: float, valid: bool) -> bool:
        """Record the controller state used (nx,) at ``index`` (time ``t``), the raw
        estimate in the controller's state (nx,; None or non-finite if there was none) and
        the stick sent; ``valid``: the tick flew a valid estimate. Returns True when the
        actuator test fires this tick (module docstring, step 2)."""
        fired = False
        pred = self._pred
        if valid and pred is not None and self._u_hist and not self.actuator_suspected:
            fired = self._actuator_test(x_used, pred, t)
        elif not valid:
            self._u_hist.clear()  # the regression needs consecutive valid ticks
        self._pred = self._predict(x_used, u, index)
        if x_raw is None or not np.all(np.isfinite(x_raw)):
            self._raw_pred = None
        elif valid:
            self._raw_pred = self._pred
        else:
            self._raw_pred = self._predict(x_raw, u, index)
        self._u_hist.insert(0, np.array(u, float))
        del self._u_hist[_LAGS:]
        return fired

    def _actuator_test(self, x: np.ndarray, pred: np.ndarray, t: float) -> bool:
        """One regression update per channel; True when the test fires (module
        docstring, step 2)."""
        c = self.cfg
        r = np.empty(4)
        r[0:3] = (x[10:13] - pred[10:13]) / self.dt
        r[3] = _rotate_inv(x[3:7], (x[7:10] - pred[7:10]) / self.dt)[2]
        dp, da = self._gate(x, pred)
        if len(self._u_hist) < _LAGS:
            return False
        lam = 1.0 - min(1.0, self.dt / c.actuator_window_s)
        n = _LAGS + 1
        Z = np.ones((4, n))  # per channel: [u_{k-1}, u_{k-2}, u_{k-3}, 1]
        Z[:, :_LAGS] = np.array(self._u_hist).T
        self._A = lam * self._A + Z[:, :, None] * Z[:, None, :]
        self._b = lam * self._b + Z * r[:, None]
        self._rr = lam * self._rr + r * r
        self._w = lam * self._w + 1.0
        try:  # one batched inverse of the four channels' normal matrices
            Ainv = np.linalg.inv(self._A + 1e-6 * np.eye(n)[None])
        except np.linalg.LinAlgError:
            return False
        coef = np.einsum("cij,cj->ci", Ainv, self._b)
        s2 = (np.maximum(self._rr - np.einsum("ci,ci->c", coef, self._b), 0.0)
              / np.maximum(self._w - n, 1.0))
        G = np.zeros((4, n))
        G[:, :_LAGS] = -1.0 / self.gains[:, None]
        theta = np.einsum("ci,ci->c", G, coef)
        var = np.einsum("ci,cij,cj->c", G, Ainv, G) * s2
        lo = theta - 2.0 * np.sqrt(np.maximum(var, 0.0))
        self.history.append((t, dp, da, float(np.linalg.norm(r[0:3])), *theta, *lo))
        self._n_ms += 1
        warm = self._n_ms * self.dt >= c.actuator_window_s - 1e-9
        bad = [ch for ch in c.actuator_channels if warm and lo[ch] > c.actuator_loss]
        if not bad:
            self._above_t0 = None
            return False
        if self._above_t0 is None:
            self._above_t0 = t
        if t - self._above_t0 < c.actuator_hold_s - 1e-9:
            return False
        self.actuator_suspected = True
        ch = max(bad, key=lambda j: lo[j])
        self.events.append(Event(t, "actuator_fault_suspected", (
            f"channel {ch} responds {100 * (1 - theta[ch]):.0f}% as strongly as the model "
            f"says (loss {theta[ch]:.2f}, lower bound {lo[ch]:.2f} > {c.actuator_loss:g}) "
            f"for {t - self._above_t0:.2f} s")))
        return True


_LAGS = 3
"""Sticks regressed on: the last three sent (servo and rotor lags spread one stick's
effect over more than one tick)."""


def _rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)ᵀ v (world → body)."""
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return R.T @ v
