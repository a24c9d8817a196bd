"""The campaign grid and one cell's flight: maneuver × condition × seed → a result dict.

:func:`run_cell` is a pure function of (spec, condition, seed): the same arguments give
the same metrics in any process, on any executor, in any order (the world and the
controller are seeded and deterministic; wall-clock times are kept apart under
``timing``). A flight that raises is recorded as status ``"error"`` with the exception's
one line, never lost: the campaign goes on.

Result keys (SI units): ``cell`` (id), ``maneuver``, ``condition``, ``seed``, ``status``
("completed" | "crashed" | "aborted" | "error"), ``cause``, ``end_time_s``,
``success`` (completed and the maneuver flown: RMS attitude error to the target or to the
intent at most :data:`~aerobat.experiments.maneuver.NOT_FLOWN_RAD`), ``not_flown``,
``rms_pos_m`` (to the pilot's intent, equal time index), ``rms_pos_target_m``,
``rms_att_rad``, ``rms_att_target_rad``, ``max_pos_m``, ``rms_hover_dev_m``,
``mean_abs_collective``, ``n_fallbacks``, ``events`` (kind → count), ``event_log`` (the
first 20 events: t, kind, message), ``wind_mps`` (the steady wind flown, NED);
``timing``: ``seconds``, ``tick_ms_median``.
"""

from __future__ import annotations

import hashlib
import math
import re
import time
from dataclasses import dataclass

import numpy as np

from aerobat.campaign.conditions import Condition
from aerobat.campaign.spec import FlightSpec

__all__ = ["Cell", "cell_id", "grid", "run_cell", "metrics_only"]


@dataclass(frozen=True)
class Cell:
    """One flight of the grid."""

    maneuver: str
    condition: str
    seed: int

    @property
    def id(self) -> str:
        return cell_id(self.maneuver, self.condition, self.seed)


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", s).strip("-.") or "x"


def cell_id(maneuver: str, condition: str, seed: int) -> str:
    """A file-name-safe id (no path separators, no leading dot): ``flips__wind-5-m-s__s003``
    plus a short hash of the exact condition name (so that distinct names never collide)."""
    h = hashlib.sha256(condition.encode()).hexdigest()[:6]
    return f"{_slug(maneuver)}__{_slug(condition)}-{h}__s{int(seed):03d}"


def grid(maneuvers, conditions, seeds: int, first_seed: int = 0) -> list[Cell]:
    """Every (maneuver, condition, seed) in a fixed order: maneuver, condition, seed; the
    world seeds ``first_seed`` .. ``first_seed + seeds - 1``."""
    return [Cell(m, c.name, s) for m in maneuvers for c in conditions
            for s in range(first_seed, first_seed + seeds)]


def _rms(a) -> float:
    a = np.asarray(a, float)
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def run_cell(spec: FlightSpec, condition: Condition, seed: int) -> dict:
    """Fly ``spec`` in ``condition`` on world seed ``seed`` (module docstring)."""
    from aerobat.experiments.autonomous import FlightConfig, attitude_errors, fly
    from aerobat.experiments.maneuver import NOT_FLOWN_RAD

    t0 = time.perf_counter()
    cid = cell_id(spec.maneuver, condition.name, seed)
    out = {"cell": cid, "maneuver": spec.maneuver, "condition": condition.name,
           "seed": int(seed)}
    wind = condition.wind(seed)
    out["wind_mps"] = [float(v) for v in wind.steady_mps]
    try:
        cfg = FlightConfig(wind=wind, disturbance_walk=spec.disturbance_walk,
                           latency_compensation_s=condition.latency_compensation_s,
                           rate_reference=spec.rate_reference)
        r = fly(spec.target, spec.model, spec.weights, config=cfg, seed=int(seed),
                reference=spec.reference, hover_point=spec.hover_point, lag=spec.lag,
                world_config=condition.world_config(), faults=condition.fault_objects())
    except Exception as e:  # recorded, never lost: the campaign goes on
        msg = f"{type(e).__name__}: {e}".splitlines()[0][:300]
        out.update({"status": "error", "cause": msg, "success": False, "not_flown": True,
                    "timing": {"seconds": time.perf_counter() - t0}})
        return out
    X = r.x_true
    n = min(X.shape[0], spec.target.x.shape[0])
    pos_t = np.linalg.norm(X[:n, 0:3] - spec.target.x[:n, 0:3], axis=1)
    att_t = attitude_errors(X[:n, 3:7], spec.target.x[:n, 3:7])
    att_target = _rms(att_t)
    not_flown = bool(att_target > NOT_FLOWN_RAD and r.rms_att_rad > NOT_FLOWN_RAD)
    kinds: dict[str, int] = {}
    for e in r.events:
        kinds[e.kind] = kinds.get(e.kind, 0) + 1
    out.update({
        "status": r.status, "cause": r.cause, "end_time_s": r.end_time_s,
        "success": bool(r.status == "completed" and not not_flown), "not_flown": not_flown,
        "rms_pos_m": r.rms_pos_m, "rms_pos_target_m": _rms(pos_t),
        "rms_att_rad": r.rms_att_rad, "rms_att_target_rad": att_target,
        "max_pos_m": r.max_pos_m, "rms_hover_dev_m": r.rms_hover_dev_m,
        "mean_abs_collective": r.mean_abs_collective, "n_fallbacks": r.n_fallbacks,
        "events": kinds,
        "event_log": [{"t": float(e.t), "kind": e.kind, "message": e.message}
                      for e in r.events[:20]],
        "timing": {"seconds": time.perf_counter() - t0, "tick_ms_median": r.tick_ms_median},
    })
    return _finite(out)


def _finite(o):
    """NaN/inf → None, recursively (JSON has neither)."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def metrics_only(result: dict) -> dict:
    """``result`` without its wall-clock ``timing`` (what must be identical between runs)."""
    return {k: v for k, v in result.items() if k != "timing"}
