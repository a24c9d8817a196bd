"""The plant interface: the one way the learning side flies a helicopter.

Everything in ``estimation/``, ``model/``, ``trajectory/`` and ``control/`` talks
to a helicopter only through this protocol (and through flight logs). The
world simulator (:class:`aerobat.sim.world.World`) implements it; so can another
simulator or a real aircraft's radio link. Keep it small: a method here is a
method every aircraft link must provide.

States are the 13-state of :mod:`aerobat.geometry` (position NED m, quaternion
body→world, velocity NED m/s, body rates rad/s); sticks are the 4 normalised
controls ``[lateral cyclic, longitudinal cyclic, tail, collective]`` in [-1, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


class ExitStatus(IntEnum):
    """How a flight (or a step of it) ended. Anything but ``OK`` ends the flight."""

    OK = 0
    CRASHED = 1  # ground contact
    OUT_OF_BOUNDS = 2  # left the configured flight envelope
    NON_FINITE = 3  # the simulation produced NaN/inf (never propagated silently)


@dataclass(frozen=True)
class Event:
    """Something worth recording in a flight's log.

    ``t`` is plant time (s); ``kind`` a short machine-readable tag (e.g. ``"crash"``,
    ``"fallback"``); ``message`` one human-readable line.
    """

    t: float
    kind: str
    message: str


@dataclass(frozen=True)
class StepResult:
    """Outcome of :meth:`Plant.step`: plant time after the step (s) and status."""

    t: float
    status: ExitStatus
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status == ExitStatus.OK


class SensorStatus(NamedTuple):
    """What an aircraft's estimator reports beside its estimate (an optional link
    extension: a plant may offer ``sensor_status() -> SensorStatus | None``).

    ``imu_age_s`` / ``camera_age_s``: time (s) since the last IMU sample / the last
    valid camera fix reached the estimator (inf: none yet); ``pos_std_m`` /
    ``att_std_rad``: the estimate's 1σ position (m) and attitude (rad) uncertainty, the
    square root of the largest variance on the diagonal of its error covariance.
    """

    imu_age_s: float
    camera_age_s: float
    pos_std_m: float
    att_std_rad: float


@runtime_checkable
class Plant(Protocol):
    """A helicopter the learning side can fly.

    * ``reset(x0, seed)`` puts the aircraft at 13-state ``x0`` (None: the plant's
      default, e.g. trimmed hover at the origin) and reseeds its randomness.
    * ``state_estimate()`` is the (13,) state the controller sees (an estimate,
      never the hidden truth).
    * ``step(u, duration)`` holds sticks ``u`` (4,) for ``duration`` seconds.
    * ``time`` is the plant clock (s, 0 at reset); ``status`` and ``events``
      report crashes, envelope exits and other happenings.
    """

    @property
    def time(self) -> float: ...

    @property
    def status(self) -> ExitStatus: ...

    @property
    def events(self) -> tuple[Event, ...]: ...

    def reset(self, x0: np.ndarray | None = None, seed: int | None = None) -> None: ...

    def state_estimate(self) -> np.ndarray: ...

    def step(self, u: np.ndarray, duration: float) -> StepResult: ...
