"""Command-line command of the estimation stage: ``estimate``.

:func:`add_commands` registers it on an ``argparse`` subparsers object (``func``
the handler ``handler(args) -> int``); plots of the result are ``aerobat plot``
(:mod:`aerobat.viz.cli`). Bad input raises
ValueError / FileNotFoundError with one line naming the file, which the
``aerobat`` entry point prints and turns into exit status 2; nothing is written
then.

::

    aerobat estimate LOG --out LOG2 [--x smoother|filter|keep] [--init log|align|truth]

``estimate`` re-runs the onboard error-state EKF and the RTS smoother on the raw
sensor streams of a log (``imu.*``, ``vision.*``: :mod:`aerobat.estimation.ekf`)
and writes a new log (atomically) with the extras ``x_filter``,
``P_filter_diag``, ``x_smoother``, ``P_smoother_diag`` at the log's times and,
by default, the smoother stream as ``x`` (the stream model and trajectory
learning use); the onboard stream as flown (:func:`onboard_stream`) is kept as
``x_onboard``. With the same filter parameters and start state, the re-estimated
filter stream equals the onboard one the World recorded (same compiled filter, same
inputs), except row 0: the World records its filter's start (the prior, before any
reading), the re-estimate the posterior after the first IMU sample.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

import numpy as np

__all__ = ["add_commands", "cmd_estimate", "reestimate", "onboard_stream", "RAW_STREAMS"]

RAW_STREAMS = ("imu.t", "imu.gyro_radps", "imu.accel_mps2", "imu.mag_unit", "vision.t",
               "vision.t_capture_s", "vision.p_m", "vision.var_m2")
"""Extras a log must carry to be re-estimated."""

_TRAILING = {"imu.gyro_radps": (3,), "imu.accel_mps2": (3,), "imu.mag_unit": (3,),
             "vision.t_capture_s": (), "vision.p_m": (3,), "vision.var_m2": ()}

X_CHOICES = ("smoother", "filter", "keep")
INIT_CHOICES = ("log", "align", "truth")


def _ekf_config(info: dict, name: str):
    from aerobat.estimation import EkfConfig

    d = info.get("ekf")
    if d is None:
        return EkfConfig()
    if not isinstance(d, dict):
        raise ValueError(f"{name}: info['ekf'] is not a JSON object")
    known = {f.name for f in dataclasses.fields(EkfConfig)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"{name}: info['ekf'] has unknown key(s) {unknown}")
    d = dict(d)
    if "mag_ned" in d and not isinstance(d["mag_ned"], list | tuple):
        raise ValueError(f"{name}: info['ekf']['mag_ned']: expected a list of 3 numbers")
    if "mag_ned" in d:
        d["mag_ned"] = tuple(d["mag_ned"])
    try:
        return EkfConfig(**d)
    except (TypeError, ValueError, OverflowError) as exc:
        key = next((k for k in d if _ekf_key_fails(EkfConfig, k, d[k])), None)
        where = f"info['ekf'][{key!r}]" if key is not None else "info['ekf']"
        raise ValueError(f"{name}: {where}: {str(exc).splitlines()[0]}") from None


def _ekf_key_fails(cls, key, value) -> bool:
    try:
        cls(**{key: value})
    except (TypeError, ValueError, OverflowError):
        return True
    return False


def onboard_stream(log) -> np.ndarray:
    """The onboard filter's 13-state stream (T, 13) as flown: ``extras["x_onboard"]`` (a
    log written by ``aerobat estimate``), else ``extras["x_filter"]`` when ``x`` is the
    smoother (``info["x_stream"] == "smoother"``, e.g. the pilot's demonstrations), else
    ``x`` (a World log)."""
    if "x_onboard" in log.extras:
        return np.asarray(log.extras["x_onboard"])
    if log.info.get("x_stream") == "smoother" and "x_filter" in log.extras:
        return np.asarray(log.extras["x_filter"])
    return np.asarray(log.x)


def _field(name: str, key: str, problem: str) -> ValueError:
    """One-line error naming the file and the extras field, as :func:`aerobat.logs.load`."""
    label = f"extras[{key!r}]"
    return ValueError(f"{name}: field {label!r}: {problem}")


def _check_raw_streams(log, name: str) -> None:
    missing = [k for k in RAW_STREAMS if k not in log.extras]
    if len(missing) == len(RAW_STREAMS):
        raise ValueError(f"{name}: carries no raw sensor streams (imu.*, vision.*) to "
                         "re-estimate from")
    if missing:
        raise _field(name, missing[0], "raw sensor stream missing")
    for k, trail in _TRAILING.items():
        a = log.extras[k]
        if a.shape[1:] != trail:
            want = "(N, " + ", ".join(map(str, trail)) + ")" if trail else "(N,)"
            raise _field(name, k, f"shape {a.shape}, expected {want}")
    if log.extras["imu.t"].shape[0] < 2:
        raise _field(name, "imu.t", "need at least two IMU samples")
    if np.any(log.extras["vision.var_m2"] <= 0.0):
        raise _field(name, "vision.var_m2", "variances must be > 0")
    late = log.extras["vision.t_capture_s"] - log.extras["vision.t"]
    if late.size and np.max(late) > 1e-9:
        k = int(np.argmax(late))
        raise _field(name, "vision.t_capture_s", f"fix {k} was captured {late[k]:.3g} s "
                     "after it arrived (capture times must not follow vision.t)")
    norm = np.linalg.norm(log.extras["imu.mag_unit"], axis=1)
    off = np.flatnonzero(~((norm > 0.5) & (norm < 1.5)))
    if off.size:
        raise _field(name, "imu.mag_unit", f"norm {norm[off[0]]:.3g} at sample {off[0]}; "
                     "expected the unit field direction (norm 1, not µT or gauss)")


def reestimate(log, *, x: str = "smoother", init: str = "log", name: str = "log"):
    """Re-run filter and smoother on a :class:`FlightLog`'s raw sensor streams.

    ``x`` which stream becomes the new log's ``x`` (``"smoother"``, ``"filter"`` or
    ``"keep"``); ``init`` the filter's start (``"log"``: row 0 of the onboard stream
    (:func:`onboard_stream`) with zero bias guesses -- for a World or demonstration log
    exactly the onboard filter's start; ``"align"``:
    :func:`aerobat.estimation.align_initial_state` from the first second of data, for
    flights that start at rest or in hover; ``"truth"``: ``x_true[0]``, evaluation
    only); the filter parameters come from ``info["ekf"]`` if present (else
    :class:`EkfConfig` defaults), the initial covariance from them. ``name`` names the
    log in error messages (ValueError, one line naming the field). Returns
    ``(new_log, estimates)`` (:class:`aerobat.estimation.LogEstimates`).
    """
    from aerobat.estimation import (
        Measurements,
        align_initial_state,
        estimate_flight,
        log_extras,
        nominal_from_x13,
    )

    if x not in X_CHOICES:
        raise ValueError(f"--x: {x!r}, expected one of {X_CHOICES}")
    if init not in INIT_CHOICES:
        raise ValueError(f"--init: {init!r}, expected one of {INIT_CHOICES}")
    _check_raw_streams(log, name)
    cfg = _ekf_config(log.info, name)
    onboard = onboard_stream(log)
    if onboard.shape != log.x.shape:
        raise ValueError(f"{name}: onboard stream shape {onboard.shape}, expected "
                         f"{log.x.shape}")
    if init == "truth" and "x_true" not in log.extras:
        raise _field(name, "x_true", "missing (needed by --init truth)")
    try:
        meas = Measurements.from_extras(log.extras)
        if init == "truth":
            x0 = nominal_from_x13(np.asarray(log.extras["x_true"][0]))
        elif init == "align":
            x0 = align_initial_state(meas, config=cfg)
        else:
            x0 = nominal_from_x13(onboard[0])
        est = estimate_flight(meas, log.t, x0=x0, config=cfg)
    except ValueError as exc:
        raise ValueError(f"{name}: {str(exc).splitlines()[0]}") from None
    extras = dict(log.extras)
    extras.update(log_extras(est))
    extras["x_onboard"] = np.ascontiguousarray(onboard)
    new_x = {"smoother": est.x_smoother, "filter": est.x_filter, "keep": log.x}[x]
    info = dict(log.info)
    r = est.filter
    info["estimation"] = {
        "command": "aerobat estimate", "source_file": os.path.basename(name),
        "x": x, "init": init, "ekf": {**dataclasses.asdict(cfg), "mag_ned": list(cfg.mag_ned)},
        "n_fixes_used": r.n_fixes_used, "n_fixes_skipped": r.n_fixes_skipped,
        "n_fixes_too_old": r.n_fixes_too_old,
    }
    if x != "keep":
        info["x_stream"] = x
    new = dataclasses.replace(log, x=np.ascontiguousarray(new_x), extras=extras, info=info)
    return new, est


def _rms_table(log) -> list[str]:
    from aerobat.geometry import state_difference

    xt = log.extras.get("x_true")
    if xt is None:
        return []
    lines = [f"{'stream':<9} {'pos m':>8} {'att rad':>8} {'vel m/s':>8} {'rate rad/s':>10}"
             "  (RMS error against x_true)"]
    for k in ("x_onboard", "x_filter", "x_smoother"):
        if k in log.extras:
            d = np.array([state_difference(a, b) for a, b in zip(xt, log.extras[k],
                                                                  strict=True)])
            r = [float(np.sqrt(np.mean(np.sum(d[:, s:s + 3] ** 2, axis=1))))
                 for s in (0, 3, 6, 9)]
            lines.append(f"{k[2:]:<9} {r[0]:8.4f} {r[1]:8.4f} {r[2]:8.4f} {r[3]:10.4f}")
    return lines


def cmd_estimate(args: argparse.Namespace) -> int:
    """``estimate``: re-run filter and smoother on LOG's raw sensors, write LOG2 atomically."""
    from aerobat.io_utils import check_output_file
    from aerobat.logs import load, save

    out = Path(args.out)
    check_output_file(out, "--out", inputs=[args.log])
    log = load(args.log)
    new, est = reestimate(log, x=args.x, init=args.init, name=str(args.log))
    save(new, out)
    r = est.filter
    print(f"{args.log}: {r.t.shape[0]} IMU samples, {r.n_fixes_used} camera fixes used, "
          f"{r.n_fixes_skipped} without a fix, {r.n_fixes_too_old} too old; x = {args.x}")
    for line in _rms_table(new):
        print(line)
    print(f"log written to {args.out}")
    return 0


def add_commands(subparsers) -> None:
    """Register ``estimate`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "estimate", help="re-run the onboard EKF and the RTS smoother on a log's raw sensors",
        description="Re-run the onboard error-state EKF and the post-flight RTS smoother on "
        "the raw sensor streams (imu.*, vision.*) of a flight log; write a new log with the "
        "filter and smoother streams and their covariance diagonals (atomic write).")
    p.add_argument("log", help="flight log (.npz) carrying raw sensor streams")
    p.add_argument("--out", required=True, help="flight log to write (.npz)")
    p.add_argument("--x", choices=X_CHOICES, default="smoother",
                   help="stream written as the log's x (default smoother; the onboard "
                   "stream as flown is kept as extras x_onboard)")
    p.add_argument("--init", choices=INIT_CHOICES, default="log",
                   help="filter start: row 0 of the onboard stream (default; a world log's "
                   "onboard start), align (TRIAD on the first second at rest/hover) or truth "
                   "(x_true[0], evaluation only)")
    p.set_defaults(func=cmd_estimate)
