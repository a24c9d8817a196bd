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
2. **Actuator check** (:meth:`FlightSupervisor.after_tick`, valid ticks only): an
   :class:`~aerobat.control.actuator_monitor.ActuatorMonitor` compares each stick's
   effect with the model's (its module docstring); a finding is event
   ``"actuator_fault_suspected"`` and is returned to the flight loop, which takes its
   fallback (recover to hover, abort, or log it and fly on).

Thresholds are measured on fault-free flights (docs/control.md, "Faults and fallbacks").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerobat.control.actuator_monitor import (
    LAGS,
    ActuatorConfig,
    ActuatorFinding,
    ActuatorMonitor,
)
from aerobat.plant import Event, SensorStatus

__all__ = ["IGNORE_SENSOR_STATUS", "SupervisorConfig", "FlightSupervisor", "Assessment"]


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of :class:`FlightSupervisor` (module docstring); SI units.

    ``gate_pos_m`` m and ``gate_att_rad`` rad: innovation gate on the estimate against
    the one-tick prediction; ``hold_s`` s: longest dead-reckoning hold; ``consistent_ticks``
    raw estimates needed to re-anchor. The estimator's report
    (:class:`~aerobat.plant.SensorStatus`): a sensor is *lost* when its last sample is
    older than ``imu_timeout_s`` / ``camera_timeout_s`` s; the estimate is *degraded* while
    the IMU is lost or its 1σ exceeds ``max_pos_std_m`` m / ``max_att_std_rad`` rad; a
    hold that began or went on for a degraded estimate may last ``sensor_hold_s`` s (inf
    for the four thresholds: not checked; :data:`IGNORE_SENSOR_STATUS` all four).
    ``actuator``: the actuator test's thresholds
    (:class:`~aerobat.control.actuator_monitor.ActuatorConfig`).
    """

    gate_pos_m: float = 2.0
    gate_att_rad: float = 0.5
    hold_s: float = 0.5
    consistent_ticks: int = 5
    imu_timeout_s: float = 0.03
    camera_timeout_s: float = 0.5
    max_pos_std_m: float = 1.0
    max_att_std_rad: float = 0.2
    sensor_hold_s: float = 2.0
    actuator: ActuatorConfig = ActuatorConfig()

    def __post_init__(self) -> None:
        for name in ("gate_pos_m", "gate_att_rad", "hold_s", "sensor_hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SupervisorConfig.{name}: {v!r} must be > 0")
        for name in ("imu_timeout_s", "camera_timeout_s", "max_pos_std_m", "max_att_std_rad"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SupervisorConfig.{name}: {getattr(self, name)!r} must be > 0 "
                                 "(inf: not checked)")
        if not (isinstance(self.consistent_ticks, int) and self.consistent_ticks >= 1):
            raise ValueError(f"SupervisorConfig.consistent_ticks: {self.consistent_ticks!r} "
                             "must be an integer >= 1")
        if not isinstance(self.actuator, ActuatorConfig):
            raise ValueError("SupervisorConfig.actuator: expected an ActuatorConfig, got "
                             f"{type(self.actuator).__name__}")

IGNORE_SENSOR_STATUS = dict(imu_timeout_s=math.inf, camera_timeout_s=math.inf,
                            max_pos_std_m=math.inf, max_att_std_rad=math.inf)
"""``SupervisorConfig(**IGNORE_SENSOR_STATUS)``: the estimate judged by the gate alone (the
behaviour before the estimator's report was used)."""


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
    what happened; ``history`` per valid tick (t s, Δp m, Δθ rad): the estimate's distance
    from its one-tick prediction (what the gate's thresholds were chosen from);
    ``status_history`` per tick with a report (t s, *SensorStatus), what the sensor
    thresholds were chosen from; ``actuator.history`` the actuator test's.
    """

    def __init__(self, predict, dt: float, gains, config: SupervisorConfig | None = None):
        self.cfg = config or SupervisorConfig()
        self.actuator = ActuatorMonitor(gains, dt, self.cfg.actuator)
        self._predict = predict
        self.dt = float(dt)
        self.events: list[Event] = []
        self.history: list[tuple[float, float, float]] = []
        self._pred = None  # prediction of this tick's state from the last one used
        self._raw_pred = None  # ... from the last raw estimate (self-consistency)
        self._hold_t0 = None
        self._hold_degraded = False  # the hold began or went on for a degraded estimate
        self._lost_since: dict[str, float] = {}  # sensor -> when it was declared lost
        self.status_history: list[tuple[float, float, float, float, float]] = []
        self._consistent = 0
        self._u_hist: list[np.ndarray] = []  # the sticks of the last valid ticks, newest first
        self._yaw_loop = None  # the model's yaw-loop term of the pending prediction
        self.actuator_finding: ActuatorFinding | None = None

    @property
    def holding(self) -> bool:
        return self._hold_t0 is not None

    def _yaw_loop_term(self, x: np.ndarray, u: np.ndarray, index: int) -> float | None:
        """The model's yaw-loop term c (rad/s²) of the prediction from ``x`` under ``u``:
        its yaw acceleration minus the same with the loop's inputs zeroed (yaw rate; in
        the rotor-lag model's 19-state also the yaw-rate filter z_z and the tail stick
        filter v_3; the tail stick; the disturbance estimate, additive, cancels). None when
        no test needs it (the tail not tested, or the actuator test stopped)."""
        c, f = self.cfg.actuator, self.actuator_finding
        if (2 not in c.channels
                or not (math.isfinite(c.yaw_loop_loss) or math.isfinite(c.yaw_change_jump))
                or (f is not None and f.action != "continue")):  # (the test has stopped)
            return None
        x0 = np.array(x, float)
        x0[12] = 0.0
        if x0.shape[0] >= 19:
            x0[15] = 0.0
            x0[18] = 0.0
        u0 = np.array(u, float)
        u0[2] = 0.0
        p0 = self._predict(x0, u0, index)
        return float((self._pred[12] - x[12] - p0[12]) / self.dt)

    def _gate(self, x: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
        return (float(np.linalg.norm(x[0:3] - ref[0:3])), _angle(x[3:7], ref[3:7]))

    def _sensors(self, status: SensorStatus | None, t: float) -> str:
        """Log sensors lost and back; the reason the estimate is degraded ("" if not)."""
        if status is None:
            return ""
        c = self.cfg
        self.status_history.append((t, *status))
        for name, age, limit in (("IMU", status.imu_age_s, c.imu_timeout_s),
                                 ("camera", status.camera_age_s, c.camera_timeout_s)):
            lost = not age <= limit
            if lost and name not in self._lost_since:
                self._lost_since[name] = t
                self.events.append(Event(t, "sensor_lost", (
                    f"{name}: no {'sample' if name == 'IMU' else 'fix'} for {age:.2f} s "
                    f"(> {limit:g} s)")))
            elif not lost and name in self._lost_since:
                self.events.append(Event(t, "sensor_recovered", (
                    f"{name}: back after {t - self._lost_since.pop(name):.2f} s")))
        why = []
        if not status.imu_age_s <= c.imu_timeout_s:
            why.append(f"no IMU sample for {status.imu_age_s:.2f} s")
        if not status.pos_std_m <= c.max_pos_std_m:
            why.append(f"position 1σ {status.pos_std_m:.2f} m > {c.max_pos_std_m:g} m")
        if not status.att_std_rad <= c.max_att_std_rad:
            why.append(f"attitude 1σ {status.att_std_rad:.2f} rad > {c.max_att_std_rad:g} rad")
        return "; ".join(why)

    def assess(self, x_raw: np.ndarray, t: float,
               status: SensorStatus | None = None) -> Assessment:
        """Check the raw estimate ``x_raw`` (13,) at time ``t`` s and the estimator's
        ``status`` (None: not reported) (module docstring, step 1); ``Assessment.x`` is a
        13-state."""
        c = self.cfg
        degraded = self._sensors(status, t)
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
        ok = ok and not degraded
        if ok:
            if self.holding:
                self.events.append(Event(t, "estimate_recovered", (
                    f"estimate valid again after {t - self._hold_t0:.2f} s of dead "
                    f"reckoning ({dp:.2f} m, {da:.2f} rad from the prediction)")))
                self._hold_t0 = None
            return Assessment("solve", np.array(x_raw, float))
        if self.holding and degraded:
            self._hold_degraded = True
        if not self.holding:
            self._hold_t0 = t
            self._hold_degraded = bool(degraded)
            if degraded:
                self.events.append(Event(t, "estimate_degraded", (
                    f"{degraded}; holding the last policy on the model's dead reckoning "
                    f"(up to {c.sensor_hold_s:g} s)")))
            elif not finite:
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
        limit = c.sensor_hold_s if self._hold_degraded else c.hold_s
        if held > c.hold_s + 1e-9:
            if finite and not degraded and self._consistent >= c.consistent_ticks:
                self.events.append(Event(t, "estimate_reanchored", (
                    f"estimate self-consistent for {self._consistent} ticks but {dp:.2f} m "
                    f"/ {da:.2f} rad from the dead-reckoned state after {held:.2f} s: "
                    "accepted, re-planning from it")))
                self._hold_t0 = None
                self.actuator.restart()
                return Assessment("reanchor", np.array(x_raw, float))
        if held > limit + 1e-9:
            what = degraded or ("non-finite" if not finite else "inconsistent")
            cause = (f"estimate lost: {what} for {held:.2f} s (> hold {limit:g} s) at "
                     f"t={t:.2f} s")
            self.events.append(Event(t, "estimate_lost", cause))
            return Assessment("abort", pred[:13].copy(), cause)
        return Assessment("hold", pred[:13].copy())

    def after_tick(self, x_used: np.ndarray, x_raw: np.ndarray | None, u: np.ndarray,
                   index: int, t: float, valid: bool,
                   ref_yaw_rate: float | None = None) -> ActuatorFinding | None:
        """Record the controller state used (nx,) at ``index`` (time ``t``), the raw
        estimate in the controller's state (nx,; None or non-finite if there was none) and
        the stick sent; ``valid``: the tick flew a valid estimate; ``ref_yaw_rate`` rad/s:
        the target's body yaw rate at ``index`` (the tail's yaw-authority test; None:
        skipped). Returns the actuator
        test's finding on the tick it fires (module docstring, step 2); the test goes on
        after a finding whose action is ``"continue"`` (logged only), only the stick-limit
        test goes on in the hover of a stick-limit finding (its escalation), and the test
        stops after any other."""
        found = None
        pred = self._pred
        if valid and pred is not None:
            self.history.append((t, *self._gate(x_used, pred)))
            f = self.actuator_finding
            if self._u_hist and (f is None or f.action == "continue"
                                 or self.actuator.in_limit_hover):
                found = self.actuator.update(x_used, pred, self._u_hist, t, self._yaw_loop,
                                             ref_yaw_rate)
                if found is not None:
                    self.actuator_finding = found
                    self.events.append(Event(t, "actuator_fault_suspected", found.message))
        elif not valid:
            self._u_hist.clear()  # the regression needs consecutive valid ticks
        self._pred = self._predict(x_used, u, index)
        self._yaw_loop = self._yaw_loop_term(x_used, u, index)
        if x_raw is None or not np.all(np.isfinite(x_raw)):
            self._raw_pred = None
        elif valid:
            self._raw_pred = self._pred
        else:
            self._raw_pred = self._predict(x_raw, u, index)
        self._u_hist.insert(0, np.array(u, float))
        del self._u_hist[LAGS:]
        return found
