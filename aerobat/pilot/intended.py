"""The container of a pilot's intended trajectory (ground truth of the intent).

An :class:`IntendedTrajectory` is what the world really can fly for one
maneuver: full world states (rigid 13-state plus hidden states, see
:mod:`aerobat.sim.state`), the sticks that fly it, and the time-varying
feedback gains of the plan. It is planned offline on the world model
(:mod:`aerobat.pilot.planner`) and read only by the pilot, the experiments and
evaluation code, never by the learning side.

NPZ keys (``allow_pickle=False``): ``format`` ("aerobat.intended/1"), ``t`` (T+1,)
s, ``x_full`` (T+1, NX), ``u`` (T, 4), ``K`` (T, 4, n) feedback gains on the plan's
error coordinates (n = 21: rigid error state then hidden states, plus 4 if the plan
penalised stick changes), ``meta`` (JSON string: maneuver, rate_hz, cost, converged,
reason, iterations, options).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aerobat.io_utils import atomic_write

FORMAT = "aerobat.intended/1"
_KEYS = {"format", "t", "x_full", "u", "K", "meta"}


@dataclass(frozen=True, eq=False)
class IntendedTrajectory:
    """A flyable plan: ``x_full`` (T+1, NX) world states at ``t`` (T+1,) s,
    sticks ``u`` (T, 4) held over ``[t_k, t_k+1)``, gains ``K`` (T, 4, n),
    and ``meta`` (JSON-serialisable: maneuver name, rate, cost, solver outcome)."""

    t: np.ndarray
    x_full: np.ndarray
    u: np.ndarray
    K: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        T1 = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if T1 < 2:
            raise ValueError(f"t: shape {np.shape(self.t)}, expected (T+1,) with T >= 1")
        checks = (("x_full", 2, T1), ("u", 2, T1 - 1), ("K", 3, T1 - 1))
        for name, nd, n in checks:
            a = getattr(self, name)
            if np.ndim(a) != nd or np.shape(a)[0] != n:
                raise ValueError(f"{name}: shape {np.shape(a)}, expected {nd}-D with {n} rows")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: non-finite values")
        if np.shape(self.u)[1] != 4 or np.shape(self.K)[1] != 4:
            raise ValueError("u/K: expected 4 sticks")
        if np.any(np.diff(self.t) <= 0):
            raise ValueError("t: not strictly increasing")
        json.dumps(self.meta)  # must be serialisable

    @property
    def maneuver(self) -> str:
        return str(self.meta.get("maneuver", ""))

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def x(self) -> np.ndarray:
        """Rigid-body 13-states (T+1, 13)."""
        return self.x_full[:, :13]


def save(traj: IntendedTrajectory, path) -> Path:
    """Write ``traj`` to ``path`` (.npz) atomically."""

    def writer(f):
        np.savez(f, format=np.array(FORMAT), t=traj.t, x_full=traj.x_full, u=traj.u, K=traj.K,
                 meta=np.array(json.dumps(traj.meta)))

    return atomic_write(path, writer)


def _check_states(traj: IntendedTrajectory) -> None:
    """Unit quaternions and plausible ranges (:func:`aerobat.logs.state_range_problem`)."""
    from aerobat.logs import QUAT_NORM_TOL, state_range_problem

    if traj.x_full.ndim != 2 or traj.x_full.shape[1] < 13:
        raise ValueError(f"field 'x_full': shape {traj.x_full.shape}, expected (T+1, >= 13)")
    dev = np.abs(np.linalg.norm(traj.x_full[:, 3:7], axis=1) - 1.0)
    if np.max(dev) > QUAT_NORM_TOL:
        raise ValueError(f"field 'x_full': quaternion at row {int(np.argmax(dev))} is not unit")
    problem = state_range_problem(traj.x_full[:, :13])
    if problem:
        raise ValueError(f"field 'x_full': {problem}")


def load(path) -> IntendedTrajectory:
    """Read an intended trajectory; errors name the file and the field."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            keys = set(z.files)
            if keys != _KEYS:
                raise ValueError(f"keys {sorted(keys ^ _KEYS)} unexpected or missing")
            if z["format"].shape != () or str(z["format"]) != FORMAT:
                raise ValueError(f"field 'format': {str(z['format'])!r}, expected {FORMAT!r}")
            meta = json.loads(str(z["meta"]))
            if not isinstance(meta, dict):
                raise ValueError(f"field 'meta': expected a JSON object, got "
                                 f"{type(meta).__name__}")
            traj = IntendedTrajectory(t=z["t"], x_full=z["x_full"], u=z["u"], K=z["K"],
                                      meta=meta)
        _check_states(traj)
        return traj
    except FileNotFoundError:
        raise
    except Exception as exc:  # zip/npz corruption, bad JSON, validation
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: {msg}") from None
