"""The learned trajectory: container, time-varying model f_t = f + β_t, NPZ file.

:class:`LearnedTrajectory` holds the hidden trajectory (times ``t`` (H,) s from 0, states
``x`` (H, 13), sticks ``u`` (H, 4), biases ``bias`` (H, 6) m/s² body / rad/s² (the
smoothed slow random walk β_t of the paper) and ``bias_feasible`` (H, 6) (β_t plus the
smoother's leftover process noise as accelerations: with it the learned trajectory is an
exact solution of f_t in velocity and body rate, what a controller wants), smoothed
standard deviations ``std`` (H, 22) of ``[δx (12), δu (4), δβ (6)]``), per demonstration
the drift ``drift`` (M, H, 3) m, alignment ``taus[k]`` (N_k,) (hidden step of every
sample), step probabilities ``d`` (M, 3), weight (0 = excluded), the aligned
demonstration samples on the learning grid (NaN = masked) and the EM record.

File format ``aerobat.learned_trajectory/1`` (``.npz``, written atomically, read with
``allow_pickle=False``); keys:

==================  =====================================================================
``format``          0-d unicode, ``"aerobat.learned_trajectory/1"``
``meta``            0-d unicode JSON: ``names``, ``options``, ``priors``, ``messages``,
                    ``iterations``, ``converged``, ``dt`` (hidden step, s)
``t``               (H,) s        ``x`` (H, 13)     ``u`` (H, 4)     ``bias`` (H, 6)
``bias_feasible``   (H, 6)
``std``             (H, 22)       ``drift`` (M, H, 3) m
``params``          (15,) crude-model parameters (:class:`CrudeModelParams` layout)
``tau``             (ΣN,) int64 concatenated alignments; ``offsets`` (M+1,) int64
``d``               (M, 3)        ``weights`` (M,)
``demo_t``          (ΣN,) s       ``demo_x`` (ΣN, 13)  ``demo_u`` (ΣN, 4)  ``demo_b`` (ΣN, 6)
``obs_var``         (22,)  observation variances   ``proc_var`` (22,) per second
``drift_walk_var``  (3,) m²/s     ``loglik`` (I,) joint log-likelihood per iteration
``changed``         (I−1,) int64 samples whose alignment changed per iteration
==================  =====================================================================

Any other or missing key, a wrong shape or dtype, or non-finite values where they are not
allowed is a :class:`LearnedFileError` naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from aerobat.io_utils import atomic_write
from aerobat.model.crude_dynamics import (
    BIAS_DIM,
    CrudeModelParams,
    crude_jacobians,
    crude_rollout,
    crude_step,
)

__all__ = ["FORMAT", "LearnedTrajectory", "LearnedFileError", "TimeVaryingModel", "save", "load"]

FORMAT = "aerobat.learned_trajectory/1"
_META = ("names", "options", "priors", "messages", "iterations", "converged", "dt")


class LearnedFileError(ValueError):
    """An invalid learned-trajectory file or container; one line naming the field."""


@dataclasses.dataclass(frozen=True)
class TimeVaryingModel:
    """f_t(x, u) = crude f(x, u; β_t) at step ``dt`` s, with analytic error-state Jacobians.

    ``params`` :class:`CrudeModelParams`, ``bias`` (H, 6) β_t.  :meth:`dynamics` gives the
    controller's :func:`aerobat.control.problem.crude_helicopter` with the same biases.
    """

    params: CrudeModelParams
    dt: float
    bias: np.ndarray

    def step(self, t: int, x, u) -> np.ndarray:
        """Next 13-state from ``x`` (13,) under ``u`` (4,) at step ``t``."""
        return crude_step(x, u, self.params, self.dt, self.bias[t])

    def jacobians(self, t: int, x, u):
        """``(A (12, 12), B (12, 4))`` of :meth:`step` in error coordinates."""
        return crude_jacobians(x, u, self.params, self.dt, self.bias[t])

    def rollout(self, x0, us) -> np.ndarray:
        """Open-loop (T+1, 13) from ``x0`` under ``us`` (T, 4) with β_0..β_{T−1}."""
        T = np.asarray(us).shape[0]
        return crude_rollout(x0, us, self.params, self.dt, self.bias[:T])

    def dynamics(self):
        """The solver's dynamics object (``aerobat.control.crude_helicopter``)."""
        from aerobat.control.problem import crude_helicopter

        return crude_helicopter(self.params, self.dt, np.ascontiguousarray(self.bias))


@dataclasses.dataclass(frozen=True, eq=False)
class LearnedTrajectory:
    """Output of :func:`aerobat.trajectory.em.learn_trajectory` (module docstring)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    bias: np.ndarray
    std: np.ndarray
    drift: np.ndarray
    params: np.ndarray
    dt: float
    taus: list
    d: np.ndarray
    weights: np.ndarray
    demo_t: list
    demo_x: list
    demo_u: list
    demo_b: list
    names: list
    obs_var: np.ndarray
    proc_var: np.ndarray
    drift_walk_var: np.ndarray
    loglik: np.ndarray
    changed: np.ndarray
    iterations: int
    converged: bool
    messages: list
    options: dict
    priors: list
    bias_feasible: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.bias_feasible is None:   # not given: the smooth β_t
            object.__setattr__(self, "bias_feasible", self.bias)
        _validate(self, "learned trajectory")

    @property
    def n_demos(self) -> int:
        return len(self.taus)

    @property
    def crude_params(self) -> CrudeModelParams:
        return CrudeModelParams.from_array(self.params)

    def model(self, feasible: bool = True) -> TimeVaryingModel:
        """f_t = f + β_t along the hidden grid (step :attr:`dt`); ``feasible``: with
        :attr:`bias_feasible` (the learned trajectory solves f_t), else the smooth β_t."""
        return TimeVaryingModel(self.crude_params, self.dt,
                                self.bias_feasible if feasible else self.bias)

    def resampled(self, rate_hz: float = 20.0):
        """``(t, x, u, bias)`` every m-th hidden step for a controller grid at ``rate_hz``
        (``1 / (rate_hz · dt)`` must be an integer m); β is an acceleration, unchanged."""
        m = 1.0 / (rate_hz * self.dt)
        if abs(m - round(m)) > 1e-6 or round(m) < 1:
            raise ValueError(f"rate_hz: {rate_hz} Hz is not the hidden rate "
                             f"{1 / self.dt:g} Hz divided by an integer")
        m = int(round(m))
        return self.t[::m], self.x[::m], self.u[::m], self.bias[::m]

    def controller_model(self, rate_hz: float = 20.0, feasible: bool = True) -> TimeVaryingModel:
        """f_t at the controller's step ``1 / rate_hz`` s along :meth:`resampled`.

        ``feasible``: β_t such that the resampled trajectory solves f_t exactly in velocity
        and body rate at that step (:func:`aerobat.trajectory.model.observed_bias`; the
        last row repeats); else the smooth β_t of :meth:`resampled`."""
        _, x, u, b = self.resampled(rate_hz)
        if feasible:
            from aerobat.trajectory.model import observed_bias

            b = observed_bias(x, u, self.params, 1.0 / rate_hz)
            b[-1] = b[-2]
        return TimeVaryingModel(self.crude_params, 1.0 / rate_hz, b)

    def aligned_biases(self) -> np.ndarray:
        """Each demonstration's observed bias (:attr:`demo_b`) on the hidden grid: (M, H, 6),
        per axis the mean of its finite samples aligned to each hidden step (:attr:`taus`;
        body m/s², rad/s²), NaN where none is."""
        H = self.t.size
        out = np.full((len(self.taus), H, 6), np.nan)
        for k, (tau, b) in enumerate(zip(self.taus, self.demo_b, strict=True)):
            tau, b = np.asarray(tau, int), np.asarray(b, float)
            for j in range(6):
                ok = np.isfinite(b[:, j])
                s = np.bincount(tau[ok], weights=b[ok, j], minlength=H)[:H]
                c = np.bincount(tau[ok], minlength=H)[:H]
                out[k, c > 0, j] = s[c > 0] / c[c > 0]
        return out

    def aligned(self, k: int):
        """Demonstration k aligned to the hidden time: ``(t_hidden (N,), x (N, 13), u (N, 4))``
        with its drift removed from the positions (masked samples stay NaN)."""
        tau = self.taus[k]
        tau_c = np.minimum(tau, self.t.size - 1)
        x = self.demo_x[k].copy()
        x[:, 0:3] -= self.drift[k, tau_c]
        return tau * self.dt, x, self.demo_u[k]


def _fail(where: str, field: str, problem: str) -> LearnedFileError:
    return LearnedFileError(f"{where}: field {field!r}: {problem}")


def _arr(where, name, a, shape, finite=True, dtype=np.float64):
    if not isinstance(a, np.ndarray) or a.dtype != dtype:
        raise _fail(where, name, f"expected a {np.dtype(dtype).name} array")
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape,
                                                                          strict=True)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise _fail(where, name, f"shape {a.shape}, expected {want}")
    if finite and dtype == np.float64 and not np.all(np.isfinite(a)):
        raise _fail(where, name, "non-finite values")


def _validate(lt: LearnedTrajectory, where: str) -> None:
    H = lt.t.shape[0] if isinstance(lt.t, np.ndarray) else -1
    _arr(where, "t", lt.t, (None,))
    if H < 2 or not np.all(np.diff(lt.t) > 0):
        raise _fail(where, "t", "needs >= 2 strictly increasing times")
    _arr(where, "x", lt.x, (H, 13))
    if np.max(np.abs(np.linalg.norm(lt.x[:, 3:7], axis=1) - 1.0)) > 1e-6:
        raise _fail(where, "x", "quaternions are not unit")
    _arr(where, "u", lt.u, (H, 4))
    _arr(where, "bias", lt.bias, (H, BIAS_DIM))
    _arr(where, "bias_feasible", lt.bias_feasible, (H, BIAS_DIM))
    _arr(where, "std", lt.std, (H, 22))
    M = len(lt.taus)
    if M < 2:
        raise _fail(where, "tau", f"needs >= 2 demonstrations, got {M}")
    _arr(where, "drift", lt.drift, (M, H, 3))
    _arr(where, "params", lt.params, (15,))
    if not (np.isfinite(lt.dt) and lt.dt > 0):
        raise _fail(where, "dt", f"{lt.dt} must be > 0")
    _arr(where, "d", lt.d, (M, 3))
    if np.any(lt.d < 0) or np.any(np.abs(lt.d.sum(axis=1) - 1.0) > 1e-9):
        raise _fail(where, "d", "rows must be probabilities summing to 1")
    _arr(where, "weights", lt.weights, (M,))
    for name in ("demo_t", "demo_x", "demo_u", "demo_b"):
        if len(getattr(lt, name)) != M:
            raise _fail(where, name, f"{len(getattr(lt, name))} entries for {M} demonstrations")
    if len(lt.names) != M:
        raise _fail(where, "names", f"{len(lt.names)} names for {M} demonstrations")
    for k in range(M):
        tau = lt.taus[k]
        _arr(where, "tau", tau, (None,), dtype=np.int64)
        N = tau.shape[0]
        st = np.diff(tau)
        if N < 1 or tau[0] != 0 or np.any((st < 1) | (st > 3)):
            raise _fail(where, "tau", f"demonstration {k}: must start at 0 with steps 1..3")
        _arr(where, "demo_t", lt.demo_t[k], (N,))
        _arr(where, "demo_x", lt.demo_x[k], (N, 13), finite=False)
        _arr(where, "demo_u", lt.demo_u[k], (N, 4), finite=False)
        _arr(where, "demo_b", lt.demo_b[k], (N, 6), finite=False)
    _arr(where, "obs_var", lt.obs_var, (22,))
    _arr(where, "proc_var", lt.proc_var, (22,))
    _arr(where, "drift_walk_var", lt.drift_walk_var, (3,))
    _arr(where, "loglik", lt.loglik, (None,))
    _arr(where, "changed", lt.changed, (None,), dtype=np.int64)


def save(lt: LearnedTrajectory, path: str | os.PathLike) -> Path:
    """Write ``lt`` to ``path`` (NPZ, atomically); returns the path."""
    offsets = np.concatenate([[0], np.cumsum([t.shape[0] for t in lt.taus])]).astype(np.int64)
    meta = {"names": list(lt.names), "options": lt.options, "priors": list(lt.priors),
            "messages": list(lt.messages), "iterations": int(lt.iterations),
            "converged": bool(lt.converged), "dt": float(lt.dt)}
    arrays = {
        "format": np.array(FORMAT), "meta": np.array(json.dumps(meta, allow_nan=False)),
        "t": lt.t, "x": lt.x, "u": lt.u, "bias": lt.bias, "bias_feasible": lt.bias_feasible,
        "std": lt.std, "drift": lt.drift,
        "params": lt.params, "tau": np.concatenate(lt.taus).astype(np.int64),
        "offsets": offsets, "d": lt.d, "weights": lt.weights,
        "demo_t": np.concatenate(lt.demo_t), "demo_x": np.concatenate(lt.demo_x),
        "demo_u": np.concatenate(lt.demo_u), "demo_b": np.concatenate(lt.demo_b),
        "obs_var": lt.obs_var, "proc_var": lt.proc_var, "drift_walk_var": lt.drift_walk_var,
        "loglik": lt.loglik, "changed": lt.changed,
    }
    return atomic_write(path, lambda f: np.savez(f, **arrays))


_KEYS = ("format", "meta", "t", "x", "u", "bias", "bias_feasible", "std", "drift", "params",
         "tau", "offsets", "d", "weights", "demo_t", "demo_x", "demo_u", "demo_b", "obs_var",
         "proc_var", "drift_walk_var", "loglik", "changed")


def load(path: str | os.PathLike) -> LearnedTrajectory:
    """Read and validate a learned-trajectory file (errors: ``"<path>: field '…': …"``)."""
    name = os.fspath(path)
    if not os.path.exists(name):
        raise FileNotFoundError(f"{name}: no such learned-trajectory file")
    try:
        z = np.load(name, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError("a single .npy array, not an .npz archive")
        with z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 -- corrupt bytes raise anything (zip, npy header)
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise LearnedFileError(f"{name}: not a readable NPZ file "
                               f"({type(exc).__name__}: {first})") from None
    try:
        return _from_arrays(name, data)
    except LearnedFileError:
        raise
    except (IndexError, KeyError, TypeError, ValueError, OverflowError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise LearnedFileError(f"{name}: invalid content ({type(exc).__name__}: {first})") from None


def _from_arrays(name: str, data: dict) -> LearnedTrajectory:
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise _fail(name, unknown[0], "unknown key")
    missing = [k for k in _KEYS if k not in data]
    if missing:
        raise _fail(name, missing[0], "missing")
    fmt = data["format"]
    if fmt.shape != () or fmt.dtype.kind != "U" or str(fmt) != FORMAT:
        got = repr(str(fmt)) if fmt.shape == () else f"dtype {fmt.dtype} shape {fmt.shape}"
        raise _fail(name, "format", f"expected {FORMAT!r}, got {got}")
    if data["meta"].shape != () or data["meta"].dtype.kind != "U":
        raise _fail(name, "meta", "expected a 0-d unicode array")
    try:
        meta = json.loads(str(data["meta"]))
    except json.JSONDecodeError:
        raise _fail(name, "meta", "not valid JSON") from None
    if not isinstance(meta, dict) or sorted(meta) != sorted(_META):
        raise _fail(name, "meta", f"expected a JSON object with keys {list(_META)}")
    for key, types in (("names", list), ("options", dict), ("priors", list),
                       ("messages", list), ("iterations", int), ("converged", bool),
                       ("dt", int | float)):
        v = meta[key]
        if not isinstance(v, types) or (key in ("iterations", "dt") and isinstance(v, bool)):
            raise _fail(name, f"meta.{key}", f"unexpected JSON type {type(v).__name__}")
    x = data["x"]
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.ndim == 2 \
            and x.shape[1] == 13 and np.all(np.isfinite(x)):
        from aerobat.logs import state_range_problem

        problem = state_range_problem(x)
        if problem:
            raise _fail(name, "x", problem)
    off = data["offsets"]
    _arr(name, "offsets", off, (None,), dtype=np.int64)
    tau = data["tau"]
    _arr(name, "tau", tau, (None,), dtype=np.int64)
    if off.size < 3 or off[0] != 0 or off[-1] != tau.size or np.any(np.diff(off) < 1):
        raise _fail(name, "offsets", "must split 'tau' into >= 2 non-empty demonstrations")
    for key in ("demo_t", "demo_x", "demo_u", "demo_b"):
        if data[key].ndim < 1 or data[key].shape[0] != tau.size:
            raise _fail(name, key, f"{data[key].shape[0]} rows, expected {tau.size}")

    def split(a):
        return [a[off[k]:off[k + 1]].copy() for k in range(off.size - 1)]

    try:
        return LearnedTrajectory(
            t=data["t"], x=data["x"], u=data["u"], bias=data["bias"],
            bias_feasible=data["bias_feasible"], std=data["std"],
            drift=data["drift"], params=data["params"], dt=float(meta["dt"]), taus=split(tau),
            d=data["d"], weights=data["weights"], demo_t=split(data["demo_t"]),
            demo_x=split(data["demo_x"]), demo_u=split(data["demo_u"]),
            demo_b=split(data["demo_b"]), names=list(meta["names"]),
            obs_var=data["obs_var"], proc_var=data["proc_var"],
            drift_walk_var=data["drift_walk_var"], loglik=data["loglik"],
            changed=data["changed"], iterations=int(meta["iterations"]),
            converged=bool(meta["converged"]), messages=list(meta["messages"]),
            options=meta["options"], priors=list(meta["priors"]))
    except LearnedFileError as exc:
        msg = str(exc).split(": ", 1)[1]
        raise LearnedFileError(f"{name}: {msg}") from None
