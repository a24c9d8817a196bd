"""What a campaign flies for one maneuver: a prepared :class:`FlightSpec`, and its file.

A campaign learns each maneuver once (demonstrations → trajectory learning → §5.2
weights, as ``aerobat experiment``'s learned arm does) and then flies that controller in
every condition and seed. The prepared spec is written to ``OUT/prepared/<maneuver>.npz``
before any flight, so that workers (local processes or Ray) and a resumed campaign fly
exactly the same controller.

File format ``aerobat.flight_spec/1`` (NPZ, ``allow_pickle=False``): arrays ``x`` (N+1, 13),
``u`` (N, 4), ``biases`` (N+1, 6) (absent: none), ``lag_correction`` (N+1, 6) (absent:
none), ``reference`` (M, 13) the pilot's intended trajectory at the control rate (what
flights are judged against), ``hover_point`` (3,) m NED, ``lag_theta`` (3, 17) (absent:
the crude controller model); ``meta`` a JSON string: ``format``, ``maneuver``, ``dt`` s,
``kind``, ``model`` (:class:`CrudeModelParams` fields), ``weights``
(:class:`RewardWeights` dict), ``lag`` (``tau_s``, ``dt``, ``r2``, ``kappa``; absent:
zeros) or null,
``disturbance_walk``, ``rate_reference`` (``FlightConfig.rate_reference``; absent:
``"zero"``, what specs prepared before the field existed were tuned with), ``source``
(how it was prepared).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerobat.control.reward import RewardWeights
from aerobat.experiments import RATE_REFERENCES
from aerobat.experiments.autonomous import Target
from aerobat.io_utils import atomic_write
from aerobat.model.crude_dynamics import CrudeModelParams

__all__ = ["FORMAT", "FlightSpec", "load_spec", "prepare_spec", "save_spec"]

FORMAT = "aerobat.flight_spec/1"


@dataclass(frozen=True, eq=False)
class FlightSpec:
    """A maneuver ready to fly: ``target`` (with β_t), the controller's ``model`` and
    ``weights``, its rotor-lag model ``lag`` (None: the crude model), the ``reference``
    (M, 13) flights are judged against and the ``hover_point`` (3,) m NED;
    ``disturbance_walk`` the observer's intensity; ``rate_reference`` the Δu reference
    (``FlightConfig.rate_reference``); ``source`` a one-line provenance."""

    maneuver: str
    target: Target
    model: CrudeModelParams
    weights: RewardWeights
    lag: object | None
    reference: np.ndarray
    hover_point: np.ndarray
    disturbance_walk: float
    source: str = ""
    rate_reference: str = "zero"

    def digest(self) -> str:
        """SHA-256 (16 hex) of the arrays and settings: a resumed campaign checks it."""
        h = hashlib.sha256()
        for a in _arrays(self).values():
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(json.dumps(_meta(self), sort_keys=True).encode())
        return h.hexdigest()[:16]


def _meta(s: FlightSpec) -> dict:
    lag = None if s.lag is None else {"tau_s": s.lag.tau_s, "dt": s.lag.dt,
                                      "r2": [float(r) for r in s.lag.r2],
                                      "kappa": [float(k) for k in s.lag.kappa]}
    meta = {"format": FORMAT, "maneuver": s.maneuver, "dt": s.target.dt, "kind": s.target.kind,
            "model": dataclasses.asdict(s.model), "weights": s.weights.to_dict(), "lag": lag,
            "disturbance_walk": s.disturbance_walk, "source": s.source}
    if s.rate_reference != "zero":  # absent in older files (their digests unchanged)
        meta["rate_reference"] = s.rate_reference
    return meta


def _arrays(s: FlightSpec) -> dict:
    a = {"x": s.target.x, "u": s.target.u, "reference": np.asarray(s.reference, float),
         "hover_point": np.asarray(s.hover_point, float)}
    if s.target.biases is not None:
        a["biases"] = s.target.biases
    if s.target.lag_correction is not None:
        a["lag_correction"] = s.target.lag_correction
    if s.lag is not None:
        a["lag_theta"] = s.lag.theta
    return a


def save_spec(spec: FlightSpec, path: str | Path) -> Path:
    """Write ``spec`` (module docstring's format) atomically; returns the path."""
    arrays = {**_arrays(spec), "meta": np.array(json.dumps(_meta(spec)))}
    return atomic_write(path, lambda f: np.savez(f, **arrays))


_ARRAYS = {"x", "u", "reference", "hover_point", "biases", "lag_correction", "lag_theta",
           "meta"}


def load_spec(path: str | Path) -> FlightSpec:
    """Read a spec written by :func:`save_spec`; a one-line ValueError naming the file and
    the field on anything malformed."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: flight spec not found")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as e:
        raise ValueError(f"{p}: not a readable NPZ flight spec ({e})") from None
    unknown = set(data) - _ARRAYS
    if unknown:
        raise ValueError(f"{p}: unknown array(s) {sorted(unknown)}")
    for k in ("x", "u", "reference", "hover_point", "meta"):
        if k not in data:
            raise ValueError(f"{p}: missing array {k!r}")
    try:
        meta = json.loads(str(data["meta"]))
    except json.JSONDecodeError as e:
        raise ValueError(f"{p}: meta: not valid JSON ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"{p}: meta.format: expected {FORMAT!r}")
    try:
        target = Target(data["x"], data["u"], float(meta["dt"]), data.get("biases"),
                        str(meta["maneuver"]), str(meta["kind"]), data.get("lag_correction"))
        model = CrudeModelParams(**meta["model"])
        weights = RewardWeights.from_dict(meta["weights"])
        lag = None
        if meta["lag"] is not None:
            from aerobat.model.rotor_lag import RotorLagModel

            L = meta["lag"]
            lag = RotorLagModel(float(L["tau_s"]), float(L["dt"]), data["lag_theta"],
                                tuple(L["r2"]), tuple(L.get("kappa", (0.0, 0.0, 0.0))))
        ref = np.asarray(data["reference"], float)
        hp = np.asarray(data["hover_point"], float)
        if ref.ndim != 2 or ref.shape[1] != 13 or not np.all(np.isfinite(ref)):
            raise ValueError(f"reference: expected finite (M, 13), got {ref.shape}")
        if hp.shape != (3,) or not np.all(np.isfinite(hp)):
            raise ValueError("hover_point: expected 3 finite values (m)")
        walk = float(meta["disturbance_walk"])
        if not (math.isfinite(walk) and walk >= 0):
            raise ValueError(f"disturbance_walk: {walk} must be >= 0")
        rr = meta.get("rate_reference", "zero")
        if rr not in RATE_REFERENCES:
            raise ValueError(f"meta.rate_reference: {rr!r}, expected one of "
                             f"{', '.join(RATE_REFERENCES)}")
    except KeyError as e:
        raise ValueError(f"{p}: meta: missing field {e}") from None
    except (ValueError, TypeError) as e:
        raise ValueError(f"{p}: {e}") from None
    return FlightSpec(str(meta["maneuver"]), target, model, weights, lag, ref, hp, walk,
                      str(meta.get("source", "")), rr)


def prepare_spec(maneuver: str, *, quick: bool = False, demo_seed: int = 0,
                 controller_model: str | None = None,
                 progress: Callable[[str], None] | None = None) -> FlightSpec:
    """Learn ``maneuver`` as the experiments' learned arm does (the cached corpus model,
    ``n_demos`` demonstrations seeded ``demo_seed``, trajectory learning, the §5.2 trials;
    ``quick``: 2 demonstrations and 1 trial) and return it ready to fly."""
    from aerobat.experiments import DEFAULT_CONTROLLER_MODEL, DEFAULT_DISTURBANCE_WALK
    from aerobat.experiments.autonomous import FlightConfig
    from aerobat.experiments.maneuver import run_maneuver
    from aerobat.experiments.models import controller_lag, crude_model
    from aerobat.maneuvers import MANEUVERS

    if maneuver not in MANEUVERS:
        raise ValueError(f"--maneuvers: {maneuver!r} unknown; available: "
                         f"{', '.join(sorted(MANEUVERS))}")
    cm = controller_model or DEFAULT_CONTROLLER_MODEL
    model = crude_model(progress=progress)
    lag = controller_lag(cm, None, progress=progress)
    cfg = FlightConfig(disturbance_walk=DEFAULT_DISTURBANCE_WALK)
    n_demos, trials = (2, 1) if quick else (5, 10)
    r = run_maneuver(maneuver, model, n_demos=n_demos, seeds=(), demo_seed=demo_seed,
                     tuning_trials=trials, config=cfg, handcoded=False, lag=lag,
                     progress=progress)
    arm = r.learned
    src = (f"learned from {n_demos} demonstrations (seed {demo_seed}), {trials} §5.2 "
           f"trials, controller model {cm}")
    return FlightSpec(maneuver, arm.target, arm.model, arm.weights, lag, r.reference.x,
                      r.reference.x[0, 0:3], cfg.disturbance_walk, src, cfg.rate_reference)
