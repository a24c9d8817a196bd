"""Actuator-fault test: does each stick still move the aircraft as the model says?

Runs inside :class:`~aerobat.control.supervisor.FlightSupervisor` on valid ticks only;
it sees what the controller sees: the state it flew (the estimate), the controller's
one-tick prediction of it from the previous tick, and the sticks sent.

The residual on each stick's axis is the model's one-step prediction error, the
disturbance estimate included: r = (ω − ω̂⁻)/dt (rad/s², body roll / pitch / yaw for
channels 0–2) and the body-z acceleration error (m/s², channel 3). Two fault hypotheses
are tested against the nominal model (r = disturbance only), each by an exponentially
weighted least-squares regression of r over ``window_s``:

* **stuck** -- the servo no longer follows the stick, so the model's stick term becomes
  the residual: r ≈ −C·(u − u_s) + b. Regressed on the last three sticks sent on the
  channel and a constant (on the tail also on the previous yaw rate, because the
  heading-hold gyro's damping, which the model has as a rate term, goes with the stuck
  tail servo): r ≈ a₁u_{k−1} + a₂u_{k−2} + a₃u_{k−3} [+ a_ω ω_{k−1}] + b. The *gain
  loss* θ = −(a₁ + a₂ + a₃)/C (C the model's stick gain C_1..C_4) is 0 when the axis
  responds as the model says and 1 when the stick has no effect; armed only while
  θ ≤ ``stuck_max`` (well above 1 the residual reverses the model's response, which a
  servo that lost it does not do: the model is wrong there, e.g. in a snap roll at
  negative collective). Off on the tail by default (``stuck_loss`` inf there): the
  yaw-loop test below replaces it.
* **slow** -- the servo follows through an extra first-order lag ``slow_tau_s`` and a
  rate limit ``slow_rate`` (travel/s) (cf. a ×3 lag, ×0.3 rate servo): the monitor runs
  that slowed servo on the sticks sent, ũ, and the effective stick error e = ũ − u (tick
  mean) is what the model misses: r ≈ g·ē + b with ē the mean of the last three e.
  θ = g/C is 0 nominally and 1 under the hypothesis. An estimate that reaches the
  controller late looks like a slowed servo on every channel at once, a slowed servo on
  its own: on a cyclic the hypothesis is armed only while θ of the other cyclic stays
  below ``slow_other_max`` (the common-mode gate; measured: uncompensated or 100 ms
  latency raise both cyclics' θ, a slowed longitudinal servo its own only); and only
  while θ ≤ ``slow_max`` (a stuck servo is not a slowed one: θ 3.8-4.7 measured).

* **yaw loop** (the tail's stuck test) -- the tail stick commands a yaw rate to the
  heading-hold gyro, whose servo closes the loop: stuck, the whole loop is gone, the
  command term *and* the rate damping, and with the controller's stick following the
  yaw rate the two cannot be told apart in the stuck regression above (collinear). The
  model's own yaw-loop term is one regressor instead: c = ω̇_z(x, u) − ω̇_z(x°, u°), the
  model's yaw acceleration minus the same with the loop's inputs zeroed (yaw rate, its
  filter and stick filter states, the tail stick; computed by the supervisor with the
  controller's model, :meth:`FlightSupervisor.after_tick`). Stuck, r ≈ −c + b: r is
  regressed on [c, 1] over ``yaw_loop_window_s`` and θ = −coef is 0 nominally and 1
  stuck. Thresholds ``yaw_loop_loss`` and ``yaw_loop_r2``, held for ``yaw_loop_hold_s``
  (a healthy tail at its travel limit in a gust opens the loop too, for moments), and θ
  at most ``yaw_loop_max`` (a residual far larger than the whole loop term is another
  mismatch, an estimate's latency, not a missing loop).
* **yaw-loop change** (the tail's second stuck test) -- in aggressive flight the model's
  loop term is itself off: a *healthy* tail's θ above sits at −0.9 in the tic-toc and
  −0.4 in the flips (measured), so a stuck tail, which lifts θ by about 1 to 2 in the
  second or two after the onset, seldom holds θ > 0 for ``yaw_loop_hold_s``. This test
  asks for the *change* instead: θ over a short window ``yaw_change_short_s`` minus θ over
  a long window ``yaw_change_base_s`` as it was ``yaw_change_lag_s`` earlier (the loop's
  own recent past, before the fault). Armed while the change's lower 2σ bound (the short
  window's standard error) exceeds ``yaw_change_jump`` and the short fit explains R² ≥
  ``yaw_change_r2``, and the short window's θ itself is at most ``yaw_loop_max`` (as
  above: a stuck tail loses the loop term once, θ ≈ 1; measured, stuck tails 0.4-1.1,
  while an estimate's latency at the airshow's snap-roll entry reads 3.1), held
  ``yaw_change_hold_s``; it waits ``yaw_change_short_s + yaw_change_lag_s`` after a
  (re)start.
* **yaw authority** (the tail's third stuck test; no model) -- once a stuck tail lets
  the helicopter spin up (4.7-7 rad/s measured in the flips, far outside what the
  model's linear yaw terms were fitted on, so neither regression above sees it), the
  controller pins the tail stick at its travel limit against the spin, and a healthy
  tail at full deflection closes a yaw-rate error within tenths of a second. Armed while
  the tail stick sent is at ``limit_stick`` or beyond on the side that would close the
  body yaw-rate error to the target's, |ω_z − ω_z,ref| > ``yaw_authority_rate``; held
  ``yaw_authority_hold_s``. It needs the target's yaw rate
  (``update(..., ref_yaw_rate=)``, from the controller's reference).
A finding of any of the three is the tail's one ``("stuck", 2)`` finding.

* **stick limit** (the stuck test where the regressions go blind; on the collective
  and, with a longer window and a larger ρ, on both cyclics) -- a stuck collective drives
  the controller's stick to its travel limit within tenths of a second (a stuck cyclic
  often does too: the test finds those whose θ's lower bound stays under the stuck
  test's threshold), and a stick held at its limit is a constant regressor: the stuck regression
  above can no longer tell a missing response from a disturbance. At the limit p = ±1
  the model's stick term is C·p, and a servo that does not follow leaves the residual
  r ≈ −C·(p − u_s): the missing fraction ρ = −r/(C·p) is ≈ 1 − u_s·p (0.8-2 measured)
  where a healthy servo leaves the disturbance only. The test fires when the stick sent
  stayed at ``limit_stick`` or beyond, on one side, for every tick of ``limit_window_s``
  and the window's mean ρ exceeds ``limit_loss``. It cannot tell stuck from slowed (a
  slowed servo still travelling toward the limit misses part of the response too), so
  its finding is its own kind, ``"limit"``, with its own fallback; a second finding in
  the fallback's hover (the channel still does not respond at its limit) is
  ``"limit"`` again with ``limit_again_action`` (on the channels of
  ``limit_again_channels``, the collective by default: a cyclic's hover is flown as a
  stuck cyclic's, the monitor stopped). Only one channel's finding is flown: once its
  hover is on, the other channels' stick-limit tests wait.

A hypothesis is *armed* on a tick when θ's lower 2σ bound is above its threshold
(``stuck_loss``, ``slow_loss``, ``yaw_loop_loss``) AND the regression explains at least
``*_r2`` of the residual's (weighted, mean-removed) variance -- the fit-quality criterion: a truly
faulted servo's hypothesis explains the residual almost exactly, while wind-driven
closed-loop correlation between sticks and residual leaves most of it unexplained. Armed
for ``hold_s`` without a break on a tested channel, it is an :class:`ActuatorFinding`
whose ``action`` is the fallback measured for that fault (``ActuatorConfig.actions``):
``"hover"``, ``"abort"`` or ``"continue"`` (logged; the maneuver goes on and the monitor
keeps testing the other hypotheses). Each (kind, channel) is reported once.

Thresholds and fallbacks are measured on recorded flights (docs/control.md, "Faults and
fallbacks"; benchmarks/actuator_detection.py). Written by hand: fault detection from the
controller's own model residuals is the project's own (no library fits this closed-loop
setting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerobat.control._monitor_kernels import ewls_step, slowed_errors
from aerobat.geometry import rotate_inv

__all__ = ["ACTIONS", "ActuatorConfig", "ActuatorFinding", "ActuatorMonitor", "KINDS", "LAGS",
           "one_step_residual", "slowed_stick_error"]

LAGS = 3
"""Sticks regressed on: the last three sent (servo and rotor lags spread one stick's
effect over more than one tick)."""

KINDS = ("stuck", "slow", "limit")
_PARTNERS = {0: (1,), 1: (0,), 2: (0, 1), 3: (0, 1)}
"""The channels whose slow θ the common-mode gate reads, per channel."""
ACTIONS = ("hover", "abort", "continue")

_DEFAULT_ACTIONS = (("stuck", 0, "hover"), ("stuck", 1, "hover"), ("stuck", 2, "continue"),
                    ("stuck", 3, "abort"), ("slow", 0, "continue"), ("slow", 1, "continue"),
                    ("slow", 2, "hover"), ("slow", 3, "continue"), ("limit", 0, "continue"),
                    ("limit", 1, "continue"), ("limit", 2, "hover"), ("limit", 3, "hover"))
"""The fallbacks, measured on the campaign's prepared flips / tictoc / airshow (nominal
condition, 3 onsets x 2 seeds each). A slowed collective is flown on (logged): on the
controllers prepared from the pilot's smooth sticks its test fires in fault-free
airshows inside the target's conditions (wind 3-5 m/s, moderate turbulence), where the
recovery hover ended the show, and no R² gate separates them (replayed on seeds 0-9:
0.85 fires there, 0.9 finds none of 18 slowed collectives); flown on, the flips' and
airshows' 12 slowed collectives all complete, as with the hover (airshow 1.7-27 m RMS
against 36-101 m with the hover, the detected flips 3.0-4.3 against 2.6-3.0 m; the
tic-toc's are found by the stick-limit test, whose hover stays, and end alike;
``python benchmarks/slow_collective_fallback.py``). With a stuck cyclic a hover is held
in only 8 of 18 flights per
cyclic (the others end in a divergence abort, up to 12 m RMS; aborting at detection
instead is ``("stuck", c, "abort")``), and a stuck collective aborts at detection (the
safety pilot takes over). A stuck tail is flown on ("continue": logged, the show goes on
under the full controller): a hover cannot hold heading without the tail (2 of the 3
detected airshows then diverged), while flown on all 3 completed (3.1-3.7 m RMS). A
slowed cyclic is flown on too: with a slowed longitudinal servo all 18 flights complete
either way (median RMS flown on / hover: flips 0.37 / 0.28 m, tic-toc 1.42 / 1.80 m,
airshow 2.49 / 2.47 m), and a false alarm then costs nothing in flight; the test goes on,
so a stuck servo first taken for a slowed one is still found as stuck. A stick-limit
finding recovers to hover; on the collective (stuck or slowed) it aborts if the
collective still does not answer there (``limit_again_action``). A cyclic's stick-limit
finding is flown on (logged; the other tests go on, so a stuck cyclic is still recovered
to hover by its stuck finding): on the controllers prepared from demonstration seed 1
it fired in 2 of 570 fault-free airshows, in calm and nominal weather (ρ 1.50-1.74 at
the same point of the show), whose recovery hover ended the show, while its hover helped
1 of the 18 stuck cyclics it finds first. Given a hover (``("limit", c, "hover")``), a
cyclic's is not escalated: like a stuck finding's it is left to the divergence abort
(escalated, 2 of 4 flips' stuck longitudinal cyclics found at the limit were aborted
where the hover held)."""


@dataclass(frozen=True)
class ActuatorConfig:
    """Thresholds of :class:`ActuatorMonitor` (module docstring).

    Per channel (lateral, longitudinal, tail, collective): ``stuck_loss`` / ``slow_loss``,
    the lower bound of θ above which a hypothesis is armed (inf: not tested; the lateral
    slow test's is 1.0: a controller that follows its target's stick changes shows the
    healthy servo's lag at θ 0.7-0.9 in most airshows, slowed lateral servos give lower
    bounds 1.01-1.80; docs/control.md, "The slowed lateral cyclic's bound");
    ``stuck_r2`` / ``slow_r2``, the least fraction of the residual's variance the
    hypothesis must explain. ``window_s`` s: the regressions' forgetting window;
    ``hold_s`` s: how long a hypothesis must stay armed; ``slow_other_max``: the slow
    hypothesis' common-mode gate, the largest θ of the partner channels (the other
    cyclic; the cyclics for the tail and collective) while it is armed (inf: no gate);
    ``slow_max``: the largest slow θ it is armed at (a residual several times the slowed
    servo's whole error is another fault: a stuck servo gives 3.8-4.7, a slowed one
    0.8-1.9, measured); ``stuck_max``: the largest stuck θ it is armed at (a stuck servo
    loses the whole response, θ = 1; well beyond, the response is reversed against the
    model's, a model wrong there: θ 1.35-1.71 in the airshow's snap roll fault-free,
    0.94-1.43 for stuck lateral servos, measured);
    ``yaw_loop_loss`` /
    ``yaw_loop_r2`` / ``yaw_loop_max`` / ``yaw_loop_window_s`` s / ``yaw_loop_hold_s`` s:
    the tail's yaw-loop test (loss inf: not tested; its own, longer window and hold: a
    healthy tail at its travel limit in a gust or a fast turn opens the loop too, but
    only for moments); ``yaw_change_jump`` / ``yaw_change_r2`` / ``yaw_change_short_s`` s /
    ``yaw_change_base_s`` s / ``yaw_change_lag_s`` s / ``yaw_change_hold_s`` s: the tail's
    yaw-loop change test (jump inf: not tested; chosen by replay, benchmarks/
    yaw_loop_change.py); ``yaw_authority_rate`` rad/s / ``yaw_authority_hold_s`` s: the
    tail's yaw-authority test (rate inf: not tested); ``channels`` / ``slow_channels``:
    stick channels tested for a stuck / a slow servo; ``slow_tau_s`` s and ``slow_rate``
    travel/s: the slow hypothesis' extra lag and rate limit (on the tail:
    ``slow_tau_tail_s``, ``slow_rate_tail``); ``limit_loss`` (per channel, inf: not
    tested), ``limit_stick`` (stick units) and ``limit_window_s`` s (one value, or one
    per channel): the stick-limit
    test, ``limit_again_action`` its second finding's fallback on the channels of
    ``limit_again_channels`` (the others' hover is not escalated); ``actions``: (kind,
    channel, action) triples, the fallback per finding; ``hover_without_tail``: the
    fallback that replaces a later finding's ``"hover"`` once the tail was found stuck (a
    recovery hover cannot hold heading without the tail: campaign-14's airshow with the
    tail stuck from 10 s, seed 1, spun at 10-17 rad/s in the hover a false cyclic finding
    asked for at 105 s and crashed 14 s later). Defaults measured in
    docs/control.md ("Faults and fallbacks"): the largest fault-free value of each
    statistic on the robustness campaign's corpus, plus a margin.
    """

    stuck_loss: tuple = (0.55, 0.55, math.inf, 0.7)
    stuck_r2: tuple = (0.6, 0.6, 0.0, 0.9)
    slow_loss: tuple = (1.0, 0.4, 0.4, 0.4)
    slow_r2: tuple = (0.7, 0.6, 0.9, 0.85)
    slow_other_max: tuple = (0.25, 0.25, math.inf, math.inf)
    slow_max: float = 3.0
    stuck_max: float = 1.5
    window_s: float = 1.0
    hold_s: float = 0.5
    channels: tuple = (0, 1, 2, 3)
    slow_channels: tuple = (0, 1, 3)
    slow_tau_s: float = 0.07
    slow_rate: float = 3.6
    slow_tau_tail_s: float = 0.04
    slow_rate_tail: float = 6.0
    yaw_loop_loss: float = 0.0
    yaw_loop_r2: float = 0.2
    yaw_loop_max: float = 2.0
    yaw_loop_window_s: float = 3.0
    yaw_loop_hold_s: float = 2.0
    yaw_change_jump: float = 1.2
    yaw_change_r2: float = 0.1
    yaw_change_short_s: float = 1.0
    yaw_change_base_s: float = 6.0
    yaw_change_lag_s: float = 2.0
    yaw_change_hold_s: float = 0.25
    yaw_authority_rate: float = 1.5
    yaw_authority_hold_s: float = 1.0
    limit_loss: tuple = (1.2, 1.2, math.inf, 1.1)
    limit_stick: float = 0.98
    limit_window_s: tuple = (0.5, 0.5, 0.4, 0.4)
    limit_again_action: str = "abort"
    limit_again_channels: tuple = (3,)
    actions: tuple = _DEFAULT_ACTIONS
    hover_without_tail: str = "abort"

    def __post_init__(self) -> None:
        for name in ("window_s", "hold_s", "slow_tau_s", "slow_rate", "slow_tau_tail_s",
                     "slow_rate_tail", "yaw_loop_window_s", "yaw_loop_hold_s",
                     "yaw_change_short_s", "yaw_change_base_s", "yaw_change_lag_s",
                     "yaw_change_hold_s", "yaw_authority_hold_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ActuatorConfig.{name}: {v!r} must be > 0")
        if not self.yaw_loop_loss >= 0:
            raise ValueError(f"ActuatorConfig.yaw_loop_loss: {self.yaw_loop_loss!r} must be "
                             ">= 0 (inf: not tested)")
        try:
            lw = ((float(self.limit_window_s),) * 4 if np.ndim(self.limit_window_s) == 0
                  else tuple(float(a) for a in self.limit_window_s))
        except (TypeError, ValueError):
            lw = ()
        if len(lw) != 4 or not all(math.isfinite(a) and a > 0 for a in lw):
            raise ValueError(f"ActuatorConfig.limit_window_s: {self.limit_window_s!r}, "
                             "expected one value or 4 (one per channel), each > 0 s")
        object.__setattr__(self, "limit_window_s", lw)
        if not 0.5 <= self.limit_stick <= 1.0:
            raise ValueError(f"ActuatorConfig.limit_stick: {self.limit_stick!r} must be in "
                             "[0.5, 1] (stick units)")
        if self.hover_without_tail not in ACTIONS:
            raise ValueError(f"ActuatorConfig.hover_without_tail: {self.hover_without_tail!r}"
                             f", expected one of {ACTIONS}")
        if self.limit_again_action not in ACTIONS:
            raise ValueError(f"ActuatorConfig.limit_again_action: {self.limit_again_action!r}"
                             f", expected one of {ACTIONS}")
        if not self.slow_max > 1:
            raise ValueError(f"ActuatorConfig.slow_max: {self.slow_max!r} must be > 1")
        if not self.stuck_max > 1:
            raise ValueError(f"ActuatorConfig.stuck_max: {self.stuck_max!r} must be > 1")
        if not self.yaw_loop_max > 1:
            raise ValueError(f"ActuatorConfig.yaw_loop_max: {self.yaw_loop_max!r} must be "
                             "> 1")
        if not self.yaw_change_jump > 0:
            raise ValueError(f"ActuatorConfig.yaw_change_jump: {self.yaw_change_jump!r} "
                             "must be > 0 (inf: not tested)")
        if not self.yaw_authority_rate > 0:
            raise ValueError(f"ActuatorConfig.yaw_authority_rate: "
                             f"{self.yaw_authority_rate!r} must be > 0 rad/s (inf: not "
                             "tested)")
        if not 0 <= self.yaw_change_r2 < 1:
            raise ValueError(f"ActuatorConfig.yaw_change_r2: {self.yaw_change_r2!r} must be "
                             "in [0, 1)")
        if not 0 <= self.yaw_loop_r2 < 1:
            raise ValueError(f"ActuatorConfig.yaw_loop_r2: {self.yaw_loop_r2!r} must be in "
                             "[0, 1)")
        for name, ok, what in (("stuck_loss", lambda v: v > 0, "> 0 (inf: not tested)"),
                               ("slow_loss", lambda v: v > 0, "> 0 (inf: not tested)"),
                               ("limit_loss", lambda v: v > 0, "> 0 (inf: not tested)"),
                               ("stuck_r2", lambda v: 0 <= v < 1, "in [0, 1)"),
                               ("slow_r2", lambda v: 0 <= v < 1, "in [0, 1)"),
                               ("slow_other_max", lambda v: v > 0, "> 0 (inf: no gate)")):
            v = getattr(self, name)
            try:
                vals = tuple(float(a) for a in v)
            except TypeError:
                vals = ()
            if len(vals) != 4 or not all(ok(a) for a in vals):
                raise ValueError(f"ActuatorConfig.{name}: {v!r}, expected 4 values (one per "
                                 f"channel) {what}")
            object.__setattr__(self, name, vals)
        for name in ("channels", "slow_channels", "limit_again_channels"):
            chs = getattr(self, name)
            if not all(isinstance(c, int) and 0 <= c <= 3 for c in chs):
                raise ValueError(f"ActuatorConfig.{name}: {chs!r}, expected stick "
                                 "channels 0..3")
        for a in self.actions:
            if (len(a) != 3 or a[0] not in KINDS or a[1] not in (0, 1, 2, 3)
                    or a[2] not in ACTIONS):
                raise ValueError(f"ActuatorConfig.actions: {a!r}, expected (kind in "
                                 f"{KINDS}, channel 0..3, action in {ACTIONS})")

    def action(self, kind: str, channel: int) -> str:
        """The fallback for a ``kind`` finding on ``channel`` (default "hover")."""
        for k, c, a in self.actions:
            if k == kind and c == channel:
                return a
        return "hover"


@dataclass(frozen=True)
class ActuatorFinding:
    """A suspected actuator fault: stick ``channel`` (0..3), ``kind`` (``"stuck"`` or
    ``"slow"``), the fallback ``action`` the flight loop takes (``"hover"``: recover to
    a hover at the estimated position; ``"abort"``: end the flight with ``message`` as
    the cause; ``"continue"``: logged only) and a one-line ``message``."""

    channel: int
    kind: str
    action: str
    message: str


def one_step_residual(x: np.ndarray, pred: np.ndarray, dt: float) -> np.ndarray:
    """The residual r (4,) on each stick's axis of the state flown ``x`` against its
    one-tick prediction ``pred`` over ``dt`` s: the body roll / pitch / yaw acceleration
    error (rad/s², channels 0-2) and the body-z acceleration error (m/s², channel 3)."""
    r = np.empty(4)
    r[0:3] = (x[10:13] - pred[10:13]) / dt
    r[3] = rotate_inv(x[3:7], (x[7:10] - pred[7:10]) / dt)[2]
    return r


def slowed_stick_error(u: float, s, tau: float, rate: float, dt: float, substeps: int = 10):
    """One control period of the slow hypothesis' servo: from position ``s`` (None: at
    ``u``), the first-order lag ``tau`` s with rate limit ``rate`` /s toward the held stick
    ``u`` over ``dt`` s (``substeps`` Euler-exact lag steps). Returns (new position, the
    period's mean position − u)."""
    if s is None:
        s = u
    h = dt / substeps
    a = 1.0 - math.exp(-h / tau)
    lim = rate * h
    acc = 0.0
    for _ in range(substeps):
        s += min(lim, max(-lim, a * (u - s)))
        acc += s
    return s, acc / substeps - u


class _EWReg:
    """Batched exponentially weighted least squares: ``m`` regressions of p regressors
    (the numerics compiled: :func:`aerobat.control._monitor_kernels.ewls_step`)."""

    RIDGE = 1e-6
    """Added to the normal matrix's diagonal (an empty or collinear window stays
    solvable)."""

    def __init__(self, m: int, p: int):
        self.A = np.zeros((m, p, p))
        self.b = np.zeros((m, p))
        self.yy = np.zeros(m)
        self.sy = np.zeros(m)
        self.w = np.zeros(m)
        self.p = p
        self._z = np.zeros((m, p))
        self._y = np.zeros(m)
        self._out = np.empty((3, m))

    def step(self, lam: np.ndarray, Z: np.ndarray | None, y: np.ndarray | None,
             G: np.ndarray):
        """Forget by ``lam`` (m,), add rows ``Z`` (m, p) with targets ``y`` (m,) (None:
        only forget); return θ = G·coef (m,), its standard error and the fit's R²
        (weighted, mean-removed) for contrast rows ``G`` (m, p)."""
        add = Z is not None
        th, se, r2 = self._out
        ewls_step(self.A, self.b, self.yy, self.sy, self.w, lam,
                  Z if add else self._z, y if add else self._y, add, G, self.RIDGE,
                  th, se, r2)
        return th.copy(), se.copy(), r2.copy()


class ActuatorMonitor:
    """The stuck / slow hypothesis tests (module docstring). ``gains`` (4,): the model's
    stick gains C_1..C_4; ``dt`` the control period s. ``history`` per tested tick: (t,
    stuck lower bounds (4,), stuck R² (4,), slow lower bounds (4,), slow R² (4,), the
    yaw-loop test's lower bound, R² and θ, the stick-limit test's window mean ρ (4,), NaN
    off the limit, the yaw-loop change test's lower bound (NaN before its lag has passed)
    and R², the yaw-authority statistic rad/s) flattened, the measurements the thresholds
    were chosen from; ``last``: kind -> (θ, lower bound, R²), each (4,) (``"yaw_loop"``
    and ``"yaw_change"``: scalars, the change's θ the short window's minus the lagged
    long window's; ``"limit"``: ρ (4,) alone; ``"yaw_authority"``: the statistic alone, a
    float, NaN without a reference), of the latest tick."""

    def __init__(self, gains, dt: float, config: ActuatorConfig | None = None):
        self.cfg = config or ActuatorConfig()
        self.gains = np.asarray(gains, float)
        if self.gains.shape != (4,) or not np.all(np.isfinite(self.gains) & (self.gains != 0)):
            raise ValueError(f"gains: expected 4 finite non-zero stick gains, got {gains!r}")
        self.dt = float(dt)
        self.history: list[tuple] = []
        self.findings: list[ActuatorFinding] = []
        self._stuck = _EWReg(4, LAGS + 2)  # [u_{k-1..k-3}, ω_{k-1} (tail only), 1]
        self._slow = _EWReg(4, 2)  # [ē, 1]
        self._Gs = np.zeros((4, LAGS + 2))
        self._Gs[:, :LAGS] = -1.0 / self.gains[:, None]
        self._Gl = np.zeros((4, 2))
        self._Gl[:, 0] = 1.0 / self.gains
        # the tail's r on [c, 1] over the yaw-loop window, the change test's short and
        # long windows
        self._loop = _EWReg(3, 2)
        self._Gy = np.tile([[-1.0, 0.0]], (3, 1))
        # the forgetting factors per tick: the stuck / slow regressions' (one per channel),
        # then the yaw-loop window's, the change test's short and long windows'
        self._lam = np.full(4, 1.0 - min(1.0, self.dt / self.cfg.window_s))
        self._lam_y = np.array([1.0 - min(1.0, self.dt / w) for w in (
            self.cfg.yaw_loop_window_s, self.cfg.yaw_change_short_s,
            self.cfg.yaw_change_base_s)])
        self._n_lag = max(1, int(round(self.cfg.yaw_change_lag_s / self.dt)))
        self._reported: set = set()
        self.last: dict = {}
        self._n_lim = np.array([max(1, int(round(w / self.dt)))
                                for w in self.cfg.limit_window_s])
        c = self.cfg
        self._servo_tau = np.array([c.slow_tau_tail_s if j == 2 else c.slow_tau_s
                                    for j in range(4)])
        self._servo_rate = np.array([c.slow_rate_tail if j == 2 else c.slow_rate
                                     for j in range(4)])
        self._servo_s = np.zeros(4)  # the slowed servos' positions
        self._servo_has = np.zeros(4, dtype=np.bool_)  # (False: start at the stick)
        # the stick-limit window: a ring of the last ρ rows and, per channel, the stick's
        # side and for how many ticks it has held it
        self._lim_rho = np.empty((int(self._n_lim.max()), 4))
        self._lim_side = np.zeros(4)
        self._lim_run = np.zeros(4, dtype=np.int64)
        # reused regressor rows of the stuck, slow and yaw-loop regressions
        self._Z = np.zeros((4, LAGS + 2))
        self._Z[:, LAGS + 1] = 1.0
        self._Zl = np.ones((4, 2))
        self._Zy = np.ones((3, 2))
        self._ry = np.empty(3)
        self.restart()

    def restart(self) -> None:
        """Forget the warm-up, the hold timers and the slowed servo's state (after a
        re-anchored estimate)."""
        self._n = 0
        self._armed = {}  # (test, channel) -> first armed tick time
        self._servo_s[:] = 0.0
        self._servo_has[:] = False
        self._e: list[np.ndarray] = []
        self._x_prev = None
        self._lim_clear()
        self._base: list[float] = []  # the long window's θ, newest first (the lag's past)

    def _slow_errors(self, u: np.ndarray) -> np.ndarray:
        """The slowed servos' mean stick errors (4,) over this period
        (:func:`slowed_stick_error` per channel, compiled)."""
        e = np.empty(4)
        slowed_errors(u, self._servo_s, self._servo_has, self._servo_tau, self._servo_rate,
                      self.dt, 10, e)
        return e

    @property
    def in_limit_hover(self) -> bool:
        """A stick-limit finding's hover is being flown: only that test goes on (its
        second finding is the escalation)."""
        return self._limit_hover_channel() is not None

    def _limit_hover_channel(self) -> int | None:
        """The channel whose stick-limit hover is being flown and watched for its
        escalation (None: none)."""
        return next((f.channel for f in self.findings if f.kind == "limit"
                     and f.action == "hover" and f.channel in self.cfg.limit_again_channels),
                    None)

    def _lim_clear(self) -> None:
        """Empty the stick-limit test's window."""
        self._lim_head = -1  # the newest row's index (-1: empty)
        self._lim_run[:] = 0

    def _limit_statistic(self, u: np.ndarray, r: np.ndarray, ok: bool) -> np.ndarray:
        """The window's mean missing fraction ρ (4,) of the stick-limit test; NaN on a
        channel whose stick left its limit (or changed side) within the window."""
        c = self.cfg
        p = np.where(np.abs(u) >= c.limit_stick, np.sign(u), 0.0)
        rho = -r / (self.gains * np.where(p == 0.0, 1.0, p))
        out = np.full(4, np.nan)
        if not ok:
            self._lim_clear()
            return out
        ring = self._lim_rho
        size = ring.shape[0]
        held = self._lim_head >= 0
        self._lim_head = (self._lim_head + 1) % size
        ring[self._lim_head] = rho
        for ch, n in enumerate(self._n_lim.tolist()):  # each channel over its own window
            side = float(p[ch])
            self._lim_run[ch] = (self._lim_run[ch] + 1 if held and side == self._lim_side[ch]
                                 else 1)
            self._lim_side[ch] = side
            # (a run of n ticks since the window was emptied: n rows in the ring, n <= size)
            if side != 0.0 and self._lim_run[ch] >= n:
                rows = (self._lim_head - np.arange(n)) % size  # newest first
                out[ch] = ring[rows, ch].mean()
        return out

    def _fallback(self, kind: str, channel: int) -> tuple[str, str]:
        """The fallback of a ``kind`` finding on ``channel`` and what to add to its
        message: ``ActuatorConfig.action``, with a ``"hover"`` replaced by
        ``hover_without_tail`` once the tail's stuck finding is on record."""
        action = self.cfg.action(kind, channel)
        if (action == "hover" and ("stuck", 2) in self._reported
                and (kind, channel) != ("stuck", 2)
                and self.cfg.hover_without_tail != "hover"):
            return self.cfg.hover_without_tail, (
                f"; {self.cfg.hover_without_tail} instead of a recovery hover: the tail was "
                "found stuck, and a hover cannot hold heading without it")
        return action, ""

    def _limit_finding(self, lim: np.ndarray) -> ActuatorFinding | None:
        """The stick-limit test's finding on this tick: the first per channel, then, in
        the hover of a first finding, that channel's second (the escalation)."""
        c = self.cfg
        hover = self._limit_hover_channel()
        for ch in range(4):
            key = ("limit", ch) if hover is None else ("limit again", ch)
            if (not lim[ch] > c.limit_loss[ch] or key in self._reported
                    or hover not in (None, ch)):
                continue
            self._reported.add(key)
            self._lim_clear()  # (the escalation needs a fresh, full window)
            action, why = (self._fallback("limit", ch) if hover is None
                           else (c.limit_again_action, ""))
            what = ("does not respond at its stick limit" if hover is None else
                    "still does not respond at its stick limit in the recovery hover")
            return ActuatorFinding(ch, "limit", action, (
                f"channel {ch} {what}: {lim[ch]:.2f} of the model's response missing "
                f"(> {c.limit_loss[ch]:g}) over {c.limit_window_s[ch]:g} s at the limit "
                f"(servo stuck or slowed){why}"))
        return None

    def update(self, x: np.ndarray, pred: np.ndarray, u_hist: list, t: float,
               yaw_loop: float | None = None,
               ref_yaw_rate: float | None = None) -> ActuatorFinding | None:
        """One regression update per channel and hypothesis from the state flown ``x``
        (nx,), its one-tick prediction ``pred`` (nx,) and the sticks sent before it
        (``u_hist``: newest first, consecutive valid ticks); ``yaw_loop`` rad/s²: the
        model's yaw-loop term c of that prediction (None: the yaw-loop test skips this
        tick); ``ref_yaw_rate`` rad/s: the target's body yaw rate at ``x``'s index (None:
        the yaw-authority test skips this tick); a finding when a test fires (at most one
        per tick, each (kind, channel) once)."""
        c = self.cfg
        x_prev, self._x_prev = self._x_prev, np.array(x[:13], float)
        if not u_hist:
            self._servo_has[:] = False
            self._e.clear()
            self._lim_clear()
            return None
        r = one_step_residual(x, pred, self.dt)
        self._e.insert(0, self._slow_errors(np.asarray(u_hist[0], float)))
        del self._e[LAGS:]
        ok = bool(np.isfinite(r).all())
        Z = None
        if len(u_hist) >= LAGS and x_prev is not None and ok:
            Z = self._Z
            for j in range(LAGS):
                Z[:, j] = u_hist[j]
            Z[2, LAGS] = x_prev[12]
        ths, ses, r2s = self._stuck.step(self._lam, Z, r, self._Gs)
        Zl = None
        if len(self._e) >= LAGS and ok:
            Zl = self._Zl
            Zl[:, 0] = np.mean(self._e, axis=0)
        thl, sel, r2l = self._slow.step(self._lam, Zl, r, self._Gl)
        Zy = None
        if yaw_loop is not None and ok and math.isfinite(yaw_loop):
            Zy = self._Zy
            Zy[:, 0] = float(yaw_loop)
        self._ry[:] = r[2]
        th3, se3, r23 = self._loop.step(self._lam_y, Zy, self._ry, self._Gy)
        lim = self._limit_statistic(np.asarray(u_hist[0], float), r, ok)
        thy, sey, r2y = th3[0], se3[0], r23[0]
        self._base.insert(0, float(th3[2]))
        del self._base[self._n_lag + 1:]
        past = self._base[-1] if len(self._base) > self._n_lag else math.nan
        thc, r2c = th3[1] - past, r23[1]
        lo_c = thc - 2.0 * se3[1]
        lo_s, lo_l = ths - 2.0 * ses, thl - 2.0 * sel
        lo_y = thy - 2.0 * sey
        auth = self._yaw_authority_error(x, u_hist[0], ref_yaw_rate)
        self.history.append((t, *lo_s, *r2s, *lo_l, *r2l, lo_y, r2y, thy, *lim, lo_c, r2c,
                             auth))
        self.last = {"stuck": (ths, lo_s, r2s), "slow": (thl, lo_l, r2l),
                     "yaw_loop": (thy, lo_y, r2y), "yaw_change": (thc, lo_c, r2c),
                     "limit": lim, "yaw_authority": auth}
        self._n += 1
        # every test waits one window after a (re)start, the stick-limit test too: right
        # after a re-anchored estimate the helicopter is off the trajectory, where f_t
        # does not hold (measured: 50-140 rad/s^2 angular residuals in a tumbling snap
        # roll, and a collective pinned there read as 1.10 of its response missing)
        elapsed = self._n * self.dt  # s since the (re)start
        warm = elapsed >= c.window_s - 1e-9
        found = self._limit_finding(lim) if warm else None
        if found is not None:
            self.findings.append(found)
            return found
        if self.in_limit_hover or not warm:
            return None
        tail = ((2,) if 2 in c.channels and elapsed >= c.yaw_loop_window_s - 1e-9
                else ())  # (its own warm-up: a full window)
        tail_c = ((2,) if 2 in c.channels and elapsed >= c.yaw_change_short_s
                  + c.yaw_change_lag_s - 1e-9 else ())  # (a full short window, then the lag)
        # the gates on θ itself: the slow test's bound and common-mode gate, the yaw loop's
        # bound (a residual far larger than the hypothesis' whole term is another fault)
        tl = thl.tolist()
        slow_gate = np.array([tl[ch] <= c.slow_max
                              and all(tl[o] < c.slow_other_max[ch] for o in _PARTNERS[ch])
                              for ch in range(4)])
        for test, kind, chans, lo, r2, th, loss, r2min, gate in (
                ("stuck", "stuck", c.channels, lo_s, r2s, ths, c.stuck_loss, c.stuck_r2,
                 ths <= c.stuck_max),
                ("slow", "slow", c.slow_channels, lo_l, r2l, thl, c.slow_loss, c.slow_r2,
                 slow_gate),
                ("yaw loop", "stuck", tail, *([v] * 4 for v in (
                    lo_y, r2y, thy, c.yaw_loop_loss, c.yaw_loop_r2, thy <= c.yaw_loop_max))),
                ("yaw change", "stuck", tail_c, *([v] * 4 for v in (
                    lo_c, r2c, thc, c.yaw_change_jump, c.yaw_change_r2,
                    th3[1] <= c.yaw_loop_max)))):
            for ch in chans:
                key = (kind, ch)
                if key in self._reported:
                    continue
                lmin, rmin = loss[ch], r2min[ch]
                if not (lo[ch] > lmin and r2[ch] >= rmin and gate[ch]):
                    self._armed.pop((test, ch), None)
                    continue
                t0 = self._armed.setdefault((test, ch), t)
                hold = {"yaw loop": c.yaw_loop_hold_s,
                        "yaw change": c.yaw_change_hold_s}.get(test, c.hold_s)
                if found is None and t - t0 >= hold - 1e-9:
                    self._reported.add(key)
                    what = ("responds as if its servo were stuck" if kind == "stuck" else
                            "responds as if its servo were slowed")
                    how = {"yaw loop": " (the yaw loop's term)",
                           "yaw change": " (the yaw loop's term: θ is its change against "
                                         f"{c.yaw_change_lag_s:g} s before)"}.get(test, "")
                    action, why = self._fallback(kind, ch)
                    found = ActuatorFinding(ch, kind, action, (
                        f"channel {ch} {what}{how} (θ {th[ch]:.2f}, lower bound "
                        f"{lo[ch]:.2f} > {lmin:g}, R² {r2[ch]:.2f} >= {rmin:g}) for "
                        f"{t - t0:.2f} s{why}"))
        if found is None and 2 in c.channels and ("stuck", 2) not in self._reported:
            found = self._yaw_authority_finding(auth, u_hist[0], t)
        if found is not None:
            self.findings.append(found)
        return found

    def _yaw_authority_error(self, x: np.ndarray, u: np.ndarray,
                             ref_yaw_rate: float | None) -> float:
        """The yaw-authority statistic: |ω_z − ω_z,ref| (rad/s) while the tail stick sent
        is at its travel limit on the side that would close that error, else 0 (NaN: no
        reference)."""
        if ref_yaw_rate is None or not math.isfinite(ref_yaw_rate):
            return math.nan
        e, u3 = float(x[12]) - float(ref_yaw_rate), float(u[2])
        pinned = abs(u3) >= self.cfg.limit_stick and u3 * e < 0.0
        return abs(e) if pinned and math.isfinite(e) else 0.0

    def _yaw_authority_finding(self, auth: float, u: np.ndarray,
                               t: float) -> ActuatorFinding | None:
        """The tail's yaw-authority test on this tick (armed while ``auth`` exceeds
        ``yaw_authority_rate``, held ``yaw_authority_hold_s``): the tail's stuck finding."""
        c = self.cfg
        if not auth > c.yaw_authority_rate:
            self._armed.pop(("yaw authority", 2), None)
            return None
        t0 = self._armed.setdefault(("yaw authority", 2), t)
        if t - t0 < c.yaw_authority_hold_s - 1e-9:
            return None
        self._reported.add(("stuck", 2))
        return ActuatorFinding(2, "stuck", c.action("stuck", 2), (
            f"channel 2 does not hold the yaw rate at its stick limit (servo stuck): "
            f"{auth:.2f} rad/s off the target's (> {c.yaw_authority_rate:g}) with the "
            f"stick at {float(u[2]):+.2f} for {t - t0:.2f} s"))
