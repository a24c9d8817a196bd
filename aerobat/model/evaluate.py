"""Held-out evaluation of dynamics models: one-step and simulated multi-step errors.

Learning side (never imports ``aerobat.sim``). A *predictor* is anything with
``dt`` (s), ``name`` (str) and ``simulate(x0s (S, 13), us (S, H, 4)) -> (S, H+1, 13)``:
:class:`aerobat.model.fit.BodyAccelModel` and
:class:`aerobat.model.baseline.LinearEulerModel` both are.

For every held-out log, windows start every ``stride_s`` seconds; the model is
started from the logged state and simulated open loop under the logged sticks
(mean over each model step) for each horizon (default 0.1, 0.5, 1 and 2 s,
plus one model step); the simulated state is compared with the logged state at
the end of the window, per state group:

* position: ``|p̂ − p|`` m; attitude: rotation angle between ``q̂`` and ``q`` rad;
* velocity: ``|v̂ − v|`` m/s (world); angular rate: ``|ω̂ − ω|`` rad/s (body).

The summary per horizon and group is the RMS over windows (and the median).
Windows whose simulation went non-finite are counted in ``diverged`` and make
the RMS infinite (reported as ``None`` in JSON). By default the comparison is
against the logged state estimate (what a real system has); ``states="truth"``
uses ``extras["x_true"]`` of world logs for starts and comparisons.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aerobat.logs import FlightLog
from aerobat.model.features import EQUATIONS, Differentiator, regression_data
from aerobat.model.fit import BodyAccelModel, check_log, windows

__all__ = [
    "GROUPS",
    "HORIZONS",
    "EvalReport",
    "acceleration_errors",
    "evaluate",
    "format_table",
    "plot_predictions",
]

HORIZONS = (0.1, 0.5, 1.0, 2.0)
"""Default simulation horizons, s."""
GROUPS = ("position_m", "attitude_rad", "velocity_mps", "rate_radps")
"""State groups of the error tables (units in the names)."""


@dataclass(frozen=True)
class EvalReport:
    """Errors of one predictor on held-out logs.

    Fields:
        name: the predictor's name; dt: its step, s.
        horizons: the horizons evaluated, s (the first is one model step).
        rms: {horizon label: {group: RMS error or inf}} (labels like ``"1s"``).
        median: {horizon label: {group: median error}}.
        n_windows, diverged: {horizon label: count}.
        by_maneuver: {maneuver: {horizon label: {group: RMS}}}.
    """

    name: str
    dt: float
    horizons: tuple[float, ...]
    rms: dict
    median: dict
    n_windows: dict
    diverged: dict
    by_maneuver: dict

    def to_dict(self) -> dict:
        def clean(o):
            if isinstance(o, dict):
                return {k: clean(v) for k, v in o.items()}
            if isinstance(o, float):
                return o if math.isfinite(o) else None
            return o

        return clean({"name": self.name, "dt": self.dt, "horizons": list(self.horizons),
                      "rms": self.rms, "median": self.median, "n_windows": self.n_windows,
                      "diverged": self.diverged, "by_maneuver": self.by_maneuver})


def _label(h: float) -> str:
    return f"{h:g}s"


def _errors(sim: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Per-window errors (S, 4) between simulated and observed end states (S, 13)."""
    e = np.empty((sim.shape[0], 4))
    e[:, 0] = np.linalg.norm(sim[:, 0:3] - obs[:, 0:3], axis=1)
    d = np.abs(np.sum(sim[:, 3:7] * obs[:, 3:7], axis=1))
    n = np.linalg.norm(sim[:, 3:7], axis=1) * np.linalg.norm(obs[:, 3:7], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        e[:, 1] = 2.0 * np.arccos(np.clip(d / n, 0.0, 1.0))
    e[:, 2] = np.linalg.norm(sim[:, 7:10] - obs[:, 7:10], axis=1)
    e[:, 3] = np.linalg.norm(sim[:, 10:13] - obs[:, 10:13], axis=1)
    e[~np.all(np.isfinite(sim), axis=1)] = np.inf
    return e


def _summ(E: np.ndarray):
    if E.shape[0] == 0:
        nan = float("nan")
        return {g: nan for g in GROUPS}, {g: nan for g in GROUPS}
    rms = {g: float(np.sqrt(np.mean(E[:, i] ** 2))) for i, g in enumerate(GROUPS)}
    med = {g: float(np.median(E[:, i])) for i, g in enumerate(GROUPS)}
    return rms, med


def evaluate(predictor, logs: FlightLog | Sequence[FlightLog], *,
             names: Sequence[str] | None = None, horizons: Sequence[float] = HORIZONS,
             stride_s: float = 0.25, states: str = "estimate",
             one_step: bool = True) -> EvalReport:
    """Simulated-error table of ``predictor`` on held-out ``logs`` (module docstring).

    Horizons are rounded to whole model steps; ``one_step`` prepends a horizon
    of one model step. Logs are checked with :func:`aerobat.model.fit.check_log`.
    """
    if isinstance(logs, FlightLog):
        logs = [logs]
    logs = list(logs)
    names = list(names) if names is not None else [f"log[{i}]" for i in range(len(logs))]
    if states not in ("estimate", "truth"):
        raise ValueError(f"states: {states!r}, expected 'estimate' or 'truth'")
    dt = float(predictor.dt)
    hs = ([dt] if one_step else []) + [float(h) for h in horizons]
    steps = [max(1, int(round(h / dt))) for h in hs]
    all_E = {i: [] for i in range(len(hs))}
    by_man: dict[str, dict[int, list]] = {}
    for log, name in zip(logs, names, strict=True):
        st = None
        if states == "truth":
            if "x_true" not in log.extras:
                raise ValueError(f"{name}: no extras['x_true'] for states='truth'")
            st = np.asarray(log.extras["x_true"])
        check_log(log, name, model_dt=dt, states=st, min_duration_s=0.0)
        man = log.maneuver or "(none)"
        for i, H in enumerate(steps):
            x0s, us, xo, _ = windows(log, dt, H, stride_s, states=st)
            if x0s.shape[0] == 0:
                continue
            with np.errstate(all="ignore"):
                sim = predictor.simulate(x0s, us)
            E = _errors(sim[:, -1], xo[:, -1])
            all_E[i].append(E)
            by_man.setdefault(man, {}).setdefault(i, []).append(E)
    rms, med, nw, div = {}, {}, {}, {}
    labels = ["one step" if (one_step and i == 0) else _label(h) for i, h in enumerate(hs)]
    for i, lab in enumerate(labels):
        E = np.concatenate(all_E[i]) if all_E[i] else np.empty((0, 4))
        rms[lab], med[lab] = _summ(E)
        nw[lab] = int(E.shape[0])
        div[lab] = int(np.sum(~np.isfinite(E[:, 0]))) if E.shape[0] else 0
    bm = {}
    for man, d in by_man.items():
        bm[man] = {labels[i]: _summ(np.concatenate(v))[0] for i, v in sorted(d.items())}
    return EvalReport(str(predictor.name), dt, tuple(steps[i] * dt for i in range(len(hs))),
                      rms, med, nw, div, bm)


def acceleration_errors(model: BodyAccelModel, logs: FlightLog | Sequence[FlightLog], *,
                        names: Sequence[str] | None = None, states: str = "estimate",
                        diff: Differentiator | None = None) -> dict:
    """RMS acceleration prediction error per equation on held-out logs.

    Returns ``{"all": {eq: rms}, "by_maneuver": {maneuver: {eq: rms}},
    "target_rms": {eq: rms of the target itself}}`` in m/s² (ax, ay, az: body linear
    acceleration) and rad/s² (wx, wy, wz), on the same smoothed accelerations as
    the fit (differentiator of the model's fit unless ``diff`` is given).
    """
    if isinstance(logs, FlightLog):
        logs = [logs]
    logs = list(logs)
    names = list(names) if names is not None else [f"log[{i}]" for i in range(len(logs))]
    if diff is None:
        d = model.fit_info.get("differentiation", {})
        diff = Differentiator(d.get("window_s", 0.11), d.get("polyorder", 3))
    res, tgt, man = [], [], []
    for log, name in zip(logs, names, strict=True):
        st = np.asarray(log.extras["x_true"]) if states == "truth" else None
        check_log(log, name, states=st, min_duration_s=0.0)
        rd = regression_data(log, diff, name=name, states=st)
        res.append(rd.target - rd.phi @ model.theta.T)
        tgt.append(rd.target)
        man += [log.maneuver or "(none)"] * rd.t.shape[0]
    R = np.concatenate(res)
    Y = np.concatenate(tgt)
    man = np.array(man)

    def rms(a):
        return {eq: float(np.sqrt(np.mean(a[:, i] ** 2))) for i, eq in enumerate(EQUATIONS)}

    return {"all": rms(R), "target_rms": rms(Y),
            "by_maneuver": {m: rms(R[man == m]) for m in sorted(set(man))}}


def format_table(reports: Sequence[EvalReport]) -> str:
    """Plain-text table: one row per (horizon, predictor), RMS per state group."""
    head = f"{'horizon':>9}  {'model':<26} {'pos m':>9} {'att rad':>9} {'vel m/s':>9} " \
           f"{'rate r/s':>9}  {'windows':>7}"
    lines = [head, "-" * len(head)]
    labels = list(reports[0].rms)
    for lab in labels:
        for r in reports:
            if lab not in r.rms:
                continue
            v = r.rms[lab]
            cells = " ".join(f"{v[g]:9.3g}" for g in GROUPS)
            extra = f" ({r.diverged[lab]} diverged)" if r.diverged.get(lab) else ""
            lines.append(f"{lab:>9}  {r.name:<26} {cells}  {r.n_windows[lab]:7d}{extra}")
    return "\n".join(lines)


def plot_predictions(predictor, log: FlightLog, *, horizon_s: float = 1.0, stride_s: float = 1.0,
                     states: str = "estimate"):
    """Figure of simulated (dashed, every ``stride_s``) against logged states over a log.

    Returns a matplotlib Figure with position, Euler angles, velocity and rates.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from aerobat.geometry import euler_batch

    st = np.asarray(log.extras["x_true"]) if states == "truth" else np.asarray(log.x)
    dt = float(predictor.dt)
    H = max(1, int(round(horizon_s / dt)))
    x0s, us, xo, t0 = windows(log, dt, H, stride_s, states=st)
    with np.errstate(all="ignore"):
        sim = predictor.simulate(x0s, us) if x0s.shape[0] else np.empty((0, H + 1, 13))
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    eul = np.unwrap(euler_batch(np.ascontiguousarray(st[:, 3:7])), axis=0)
    series = [(st[:, 0:3], "position m"), (eul, "roll/pitch/yaw rad"),
              (st[:, 7:10], "velocity m/s"), (st[:, 10:13], "rate rad/s")]
    tt = np.arange(H + 1) * dt
    for ax, (y, lab) in zip(axes, series, strict=True):
        for j in range(3):
            ax.plot(log.t, y[:, j], color=f"C{j}", lw=1.0)
        ax.set_ylabel(lab)
    for s in range(sim.shape[0]):
        e = euler_batch(np.ascontiguousarray(sim[s, :, 3:7]))
        k0 = int(np.searchsorted(log.t, t0[s]))
        e = np.unwrap(e, axis=0)
        e += np.round((eul[k0] - e[0]) / (2 * np.pi)) * 2 * np.pi
        for ax, y in zip(axes, (sim[s, :, 0:3], e, sim[s, :, 7:10], sim[s, :, 10:13]),
                         strict=True):
            for j in range(3):
                ax.plot(t0[s] + tt, y[:, j], color=f"C{j}", lw=0.8, ls="--")
    axes[-1].set_xlabel("time s")
    axes[0].set_title(f"{predictor.name}: logged (solid) vs simulated {horizon_s:g} s ahead "
                      "(dashed)")
    fig.tight_layout()
    return fig
