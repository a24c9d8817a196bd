"""Actuator-fault test: does each stick still move the aircraft as the model says?

Runs inside :class:`~aerobat.control.supervisor.FlightSupervisor` on valid ticks only;
it sees what the controller sees: the state it flew (the estimate), the controller's
one-tick prediction of it from the previous tick, and the sticks sent.

The model's one-step prediction error on each stick's axis -- r = (ω − ω̂⁻)/dt (rad/s²,
body roll / pitch / yaw for channels 0–2) and the body-z acceleration error (m/s²,
channel 3), the disturbance estimate included -- is regressed, by exponentially weighted
least squares over ``window_s``, on the last three sticks sent on that channel and a
constant: r ≈ a₁u_{k−1} + a₂u_{k−2} + a₃u_{k−3} + b. The *gain loss* θ = −(a₁ + a₂ +
a₃)/C (C the model's stick gain, C_1..C_4) is 0 when the axis responds as the model says
(however the servo and rotor lags spread the response over the three ticks) and 1 when
the stick has no effect (a stuck servo: the residual is then −C·u). When θ's lower 2σ
bound stays above ``loss`` for ``hold_s`` on a tested channel, the monitor reports an
:class:`ActuatorFinding` (the flight loop then recovers to hover). A slowed servo keeps
its static gain, so this test does not see it (it flags lost authority, not bandwidth).

Thresholds are measured on fault-free flights (docs/control.md, "Faults and fallbacks").
Written by hand: fault detection from the controller's own model residuals is the
project's own (no library fits this closed-loop setting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ActuatorConfig", "ActuatorFinding", "ActuatorMonitor", "LAGS"]

LAGS = 3
"""Sticks regressed on: the last three sent (servo and rotor lags spread one stick's
effect over more than one tick)."""


@dataclass(frozen=True)
class ActuatorConfig:
    """Thresholds of :class:`ActuatorMonitor` (module docstring).

    ``loss``: fraction of the model's stick gain lost before a finding (inf disables the
    test); ``window_s`` s: the regression's forgetting window; ``hold_s`` s: how long the
    lower bound must stay above ``loss``; ``channels``: stick channels tested. By default
    the two cyclics only. The tail is not tested: its stick commands the heading-hold
    gyro, whose saturation in aggressive flight looks like a stuck servo to the test. Nor
    is the collective: in the robustness campaign (8 m/s wind, moderate turbulence) it
    raised false alarms in 5 of 20 airshows (lower bounds 0.57–0.72), each of which ended
    the show in a recovery hover 60 m RMS from the intent, while with a truly stuck
    collective the recovery hover cannot be held either (3 of 3 flips aborted after it).
    """

    loss: float = 0.55
    window_s: float = 1.0
    hold_s: float = 0.5
    channels: tuple = (0, 1)

    def __post_init__(self) -> None:
        for name in ("window_s", "hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ActuatorConfig.{name}: {v!r} must be > 0")
        if not self.loss > 0:
            raise ValueError(f"ActuatorConfig.loss: {self.loss!r} must be > 0 (inf: no "
                             "actuator test)")
        if not all(isinstance(c, int) and 0 <= c <= 3 for c in self.channels):
            raise ValueError(f"ActuatorConfig.channels: {self.channels!r}, expected stick "
                             "channels 0..3")


@dataclass(frozen=True)
class ActuatorFinding:
    """A suspected actuator fault: stick ``channel`` (0..3), ``kind`` (``"lost_gain"``),
    the fallback ``action`` the flight loop takes (``"hover"``: recover to a hover at the
    estimated position; ``"abort"``: end the flight with ``message`` as the cause) and a
    one-line ``message``."""

    channel: int
    kind: str
    action: str
    message: str


class ActuatorMonitor:
    """The gain-loss test (module docstring). ``gains`` (4,): the model's stick gains
    C_1..C_4; ``dt`` the control period s. ``history`` per tested tick: (t, θ (4,), lower
    bounds (4,)) flattened, the measurements the thresholds were chosen from."""

    def __init__(self, gains, dt: float, config: ActuatorConfig | None = None):
        self.cfg = config or ActuatorConfig()
        self.gains = np.asarray(gains, float)
        if self.gains.shape != (4,) or not np.all(np.isfinite(self.gains) & (self.gains != 0)):
            raise ValueError(f"gains: expected 4 finite non-zero stick gains, got {gains!r}")
        self.dt = float(dt)
        self.history: list[tuple] = []
        n = LAGS + 1
        self._A = np.zeros((4, n, n))
        self._b = np.zeros((4, n))
        self._rr = np.zeros(4)
        self._w = np.zeros(4)
        self._n = 0
        self._above_t0 = None

    def restart(self) -> None:
        """Forget the warm-up and the hold timer (after a re-anchored estimate)."""
        self._n = 0
        self._above_t0 = None

    def update(self, x: np.ndarray, pred: np.ndarray, u_hist: list, t: float
               ) -> ActuatorFinding | None:
        """One regression update per channel from the state flown ``x`` (nx,), its one-tick
        prediction ``pred`` (nx,) and the sticks sent before it (``u_hist``: newest first,
        at least :data:`LAGS` consecutive valid ticks); a finding when the test fires."""
        c = self.cfg
        if len(u_hist) < LAGS:
            return None
        r = np.empty(4)
        r[0:3] = (x[10:13] - pred[10:13]) / self.dt
        r[3] = _rotate_inv(x[3:7], (x[7:10] - pred[7:10]) / self.dt)[2]
        lam = 1.0 - min(1.0, self.dt / c.window_s)
        n = LAGS + 1
        Z = np.ones((4, n))  # per channel: [u_{k-1}, u_{k-2}, u_{k-3}, 1]
        Z[:, :LAGS] = np.array(u_hist[:LAGS]).T
        self._A = lam * self._A + Z[:, :, None] * Z[:, None, :]
        self._b = lam * self._b + Z * r[:, None]
        self._rr = lam * self._rr + r * r
        self._w = lam * self._w + 1.0
        try:  # one batched inverse of the four channels' normal matrices
            Ainv = np.linalg.inv(self._A + 1e-6 * np.eye(n)[None])
        except np.linalg.LinAlgError:
            return None
        coef = np.einsum("cij,cj->ci", Ainv, self._b)
        s2 = (np.maximum(self._rr - np.einsum("ci,ci->c", coef, self._b), 0.0)
              / np.maximum(self._w - n, 1.0))
        G = np.zeros((4, n))
        G[:, :LAGS] = -1.0 / self.gains[:, None]
        theta = np.einsum("ci,ci->c", G, coef)
        var = np.einsum("ci,cij,cj->c", G, Ainv, G) * s2
        lo = theta - 2.0 * np.sqrt(np.maximum(var, 0.0))
        self.history.append((t, *theta, *lo))
        self._n += 1
        warm = self._n * self.dt >= c.window_s - 1e-9
        bad = [ch for ch in c.channels if warm and lo[ch] > c.loss]
        if not bad:
            self._above_t0 = None
            return None
        if self._above_t0 is None:
            self._above_t0 = t
        if t - self._above_t0 < c.hold_s - 1e-9:
            return None
        ch = max(bad, key=lambda j: lo[j])
        return ActuatorFinding(ch, "lost_gain", "hover", (
            f"channel {ch} responds {100 * (1 - theta[ch]):.0f}% as strongly as the model "
            f"says (loss {theta[ch]:.2f}, lower bound {lo[ch]:.2f} > {c.loss:g}) for "
            f"{t - self._above_t0:.2f} s"))


def _rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)ᵀ v (world → body)."""
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return R.T @ v
