"""The world as a plant: one simulated helicopter behind :class:`aerobat.plant.Plant`.

:class:`World` owns the full hidden state (rigid body plus flapping, rotor
speed, servos, gyro and governor states), the flight's wind series and the
state-estimate model. The learning side gets only what a real aircraft's link
would give: the 13-state *estimate*, the clock and the exit status. World-side
code (the pilot, experiments' evaluation) may also read the truth.

A flight is recorded at the simulation rate and exported with :meth:`World.to_log`
as a :class:`aerobat.logs.FlightLog` whose ``x`` is the estimate the controller
saw and whose extra stream ``x_true`` is the ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerobat.logs import FlightLog
from aerobat.plant import Event, ExitStatus, StepResult
from aerobat.sim import state as S
from aerobat.sim.estimate_noise import EstimateNoiseConfig, EstimateStream
from aerobat.sim.params import XCELL60, Airframe, pack
from aerobat.sim.rollout import Envelope, rollout
from aerobat.sim.trim import Trim, trim_hover
from aerobat.sim.wind import WindConfig, wind_series

_STATUS_KIND = {
    ExitStatus.CRASHED: "crash",
    ExitStatus.OUT_OF_BOUNDS: "out_of_bounds",
    ExitStatus.NON_FINITE: "non_finite",
}


DEFAULT_ALTITUDE_M = 10.0
"""Altitude (m above the ground plane z = 0) of the default start state."""

WORLD_ENVELOPE = Envelope(ground_z=0.0, half_size=(300.0, 300.0, 300.0), max_distance=400.0)
"""Default flight envelope: flat ground at z = 0 (NED), a 300 m box around the origin."""


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines a simulated flight except the seed.

    ``dt`` is the integration step, s (RK4; 0.01 s = 100 Hz). ``estimate`` None
    feeds the controller the true state (a fast, idealised option).
    ``max_duration_s`` bounds a flight; the wind series is drawn up to it at reset
    so a flight's wind does not depend on how the controller chunks its steps.
    """

    airframe: Airframe = XCELL60
    dt: float = 0.01
    wind: WindConfig = field(default_factory=WindConfig)
    estimate: EstimateNoiseConfig | None = field(default_factory=EstimateNoiseConfig)
    envelope: Envelope = field(default_factory=lambda: WORLD_ENVELOPE)
    max_duration_s: float = 600.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and 0.0 < self.dt <= 0.05):
            raise ValueError(f"WorldConfig.dt: {self.dt} s, expected 0 < dt <= 0.05")
        if not (np.isfinite(self.max_duration_s) and self.max_duration_s > 0):
            raise ValueError(f"WorldConfig.max_duration_s: {self.max_duration_s} must be > 0")


def hidden_from_trim(x13: np.ndarray, trim: Trim) -> np.ndarray:
    """Full world state (NX,) for rigid 13-state ``x13`` with hidden states from ``trim``."""
    xf = np.array(trim.x_full, dtype=float)
    xf[:13] = x13
    return xf


class World:
    """One simulated helicopter implementing :class:`aerobat.plant.Plant`.

    ``seed`` seeds the wind and the estimate noise; the same seed and the same
    sticks give bit-identical flights.
    """

    def __init__(self, config: WorldConfig | None = None, seed: int = 0):
        self.config = config or WorldConfig()
        self._p = pack(self.config.airframe)
        self._hover = trim_hover(self.config.airframe)
        self._seed = seed
        self.reset(seed=seed)

    # ----- Plant protocol ---------------------------------------------------------
    @property
    def time(self) -> float:
        return self._k * self.config.dt

    @property
    def status(self) -> ExitStatus:
        return self._status

    @property
    def events(self) -> tuple[Event, ...]:
        return tuple(self._events)

    def reset(self, x0: np.ndarray | None = None, seed: int | None = None) -> None:
        """Start a flight at 13-state ``x0`` (None: trimmed hover 10 m above the origin).

        Hidden states (flapping, rotor speed, servos, gyro, governor) start at
        their hover-trim values; use :meth:`reset_full` to set them too.
        """
        if x0 is None:
            xf0 = np.array(self._hover.x_full, dtype=float)
            xf0[2] = -DEFAULT_ALTITUDE_M
        else:
            x0 = np.asarray(x0, dtype=float)
            if x0.shape != (13,) or not np.all(np.isfinite(x0)):
                raise ValueError(f"x0: expected a finite (13,) state, got shape {x0.shape}")
            xf0 = hidden_from_trim(x0, self._hover)
        self.reset_full(xf0, seed=seed)

    def reset_full(self, xf0: np.ndarray, seed: int | None = None) -> None:
        """Start a flight at full world state ``xf0`` (NX,) (world-side callers only)."""
        xf0 = np.asarray(xf0, dtype=float)
        if xf0.shape != (S.NX,) or not np.all(np.isfinite(xf0)):
            raise ValueError(f"xf0: expected a finite ({S.NX},) world state, got {xf0.shape}")
        xf0 = xf0.copy()
        xf0[3:7] /= np.linalg.norm(xf0[3:7])
        if seed is not None:
            self._seed = seed
        cfg = self.config
        rng_wind, rng_est = (np.random.default_rng(s)
                             for s in np.random.SeedSequence(self._seed).spawn(2))
        n_max = int(np.ceil(cfg.max_duration_s / cfg.dt)) + 1
        self._wind = wind_series(cfg.wind, n_max, cfg.dt, rng_wind)
        self._stream = (EstimateStream(cfg.estimate, cfg.dt, rng_est)
                        if cfg.estimate is not None else None)
        self._k = 0
        self._xf = xf0
        self._status = ExitStatus.OK
        self._events: list[Event] = []
        est0 = self._stream.reset(xf0[:13]) if self._stream else xf0[:13].copy()
        self._est = est0
        self._rec_x_true = [xf0[:13].copy()[None]]
        self._rec_x_est = [est0[None]]
        self._rec_u: list[np.ndarray] = []

    def state_estimate(self) -> np.ndarray:
        """The 13-state the controller sees (estimate with noise and latency)."""
        return self._est.copy()

    def step(self, u: np.ndarray, duration: float) -> StepResult:
        """Hold sticks ``u`` (4,) in [-1, 1] for ``duration`` s (a multiple of ``dt``)."""
        if self._status != ExitStatus.OK:
            return StepResult(self.time, self._status, "flight already ended")
        u = np.asarray(u, dtype=float)
        if u.shape != (4,) or not np.all(np.isfinite(u)):
            raise ValueError(f"u: expected finite sticks of shape (4,), got {u!r}")
        dt = self.config.dt
        n = int(round(duration / dt))
        if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
            raise ValueError(f"duration: {duration} s is not a positive multiple of dt={dt} s")
        if self._k + n >= self._wind.shape[0]:
            raise ValueError(f"duration: flight would exceed max_duration_s="
                             f"{self.config.max_duration_s} s")
        U = np.repeat(np.clip(u, -1.0, 1.0)[None], n, axis=0)
        r = rollout(self._xf, U, wind=self._wind[self._k:self._k + n],
                    airframe=self._p, dt=dt, envelope=self.config.envelope)
        m = r.end_step  # steps actually flown
        xs = r.x_full[1:m + 1]
        for i in range(m):
            est = self._stream.push(xs[i, :13]) if self._stream else xs[i, :13].copy()
            self._rec_x_est.append(est[None])
            self._est = est
        self._rec_x_true.append(xs[:, :13].copy())
        self._rec_u.append(U[:m])
        if m > 0:
            self._xf = xs[-1].copy()
        self._k += m
        if r.status != ExitStatus.OK:
            self._status = ExitStatus(int(r.status))
            msg = f"{self._status.name.lower()} at t={self.time:.2f} s"
            self._events.append(Event(self.time, _STATUS_KIND[self._status], msg))
            return StepResult(self.time, self._status, msg)
        return StepResult(self.time, ExitStatus.OK)

    # ----- world-side extras ------------------------------------------------------
    def true_state(self) -> np.ndarray:
        """The true 13-state (world-side code and evaluation only)."""
        return self._xf[:13].copy()

    def full_state(self) -> np.ndarray:
        """The full hidden world state (NX,) (world-side code only)."""
        return self._xf.copy()

    @property
    def hover_trim(self) -> Trim:
        return self._hover

    def to_log(self, *, maneuver: str = "", source: str = "sim") -> FlightLog:
        """The flight so far as a :class:`FlightLog` at the simulation rate.

        ``x`` is the state estimate, ``extras["x_true"]`` the truth, ``extras["wind"]``
        the wind (T, 3) m/s NED; ``u[k]`` is held from ``t[k]`` (the last row repeats
        the last stick). ``info`` holds the exit status, events and configuration.
        """
        x_est = np.concatenate(self._rec_x_est)
        x_true = np.concatenate(self._rec_x_true)
        T = x_est.shape[0]
        rec_u = [a for a in self._rec_u if a.shape[0]]
        u = np.concatenate(rec_u + [rec_u[-1][-1:]]) if rec_u else np.zeros((1, 4))
        t = np.arange(T) * self.config.dt
        info = {
            "status": self._status.name,
            "events": [{"t": e.t, "kind": e.kind, "message": e.message} for e in self._events],
            "dt": self.config.dt,
            "wind": self.config.wind.to_dict(),
            "estimate": None if self.config.estimate is None else self.config.estimate.to_dict(),
        }
        return FlightLog(t=t, x=x_est, u=u, rate_hz=1.0 / self.config.dt, source=source,
                         maneuver=maneuver, seed=self._seed,
                         extras={"x_true": x_true, "wind": self._wind[:T].copy()}, info=info)
