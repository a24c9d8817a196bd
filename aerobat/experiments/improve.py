"""Model improvement (§6.3): fly, add the flight's data to the model, fly again.

Round 0 flies the learned target with the corpus model; the §5.2 weights are kept from
round 0. Two ways to use a round's flights (``mode``):

* ``"biases"`` (default): the time-varying model along the trajectory is corrected with
  the flights' own prediction errors. At every control step t of every flight, the
  one-step residual of f_t on the logged estimate, ``x_{t+1} − f_t(x_t, u_t)``, is turned
  back into the acceleration it implies (body linear m/s², angular rad/s²; exact for the
  semi-implicit step), averaged over the round's data flights (flown with seeds of their
  own, not the reported ones), smoothed (centred moving average
  of ``smooth_s``) and added, times ``gain``, to β_t. The flights stay near the target, so
  this is data "from the same vicinity of the target trajectory" (§6.3).
* ``"refit"``: the flights' logs join the corpus with weight ``new_weight``
  (:func:`aerobat.model.fit.refit`, same options), the crude model is refitted and the
  target learned again from the same demonstrations with it.

Reported: RMS position error to the intent per round (mean over the seeds).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aerobat.experiments.autonomous import FlightConfig, FlightResult, Target, fly
from aerobat.experiments.maneuver import ManeuverResult, TargetProvider, learned_provider
from aerobat.experiments.models import strip
from aerobat.geometry import quat_to_rotmat
from aerobat.model.crude_dynamics import CrudeModelParams, crude_step
from aerobat.model.fit import refit

__all__ = ["ImprovementResult", "bias_residuals", "improve"]


DATA_SEED = 20_000
"""World seeds of the bias-refinement data flights: ``DATA_SEED + 100 round + seed``."""


def bias_residuals(res: FlightResult, target: Target, params: CrudeModelParams
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per-step acceleration residuals (N, 6) of ``target``'s f_t on the flight's logged
    estimate (NaN past the flight's end) and the mask (N,) of steps flown."""
    dt = target.dt
    m = int(round(dt * res.log.rate_hz))
    x = np.asarray(res.log.x)[::m]
    u = res.u
    N = target.steps
    n = min(u.shape[0], x.shape[0] - 1, N)
    out = np.full((N, 6), np.nan)
    b = target.biases if target.biases is not None else np.zeros((N + 1, 6))
    for t in range(n):
        pred = crude_step(x[t], u[t], params, dt, b[t])
        R = quat_to_rotmat(x[t, 3:7])
        out[t, 0:3] = R.T @ (x[t + 1, 7:10] - pred[7:10]) / dt
        out[t, 3:6] = (x[t + 1, 10:13] - pred[10:13]) / dt
    return out, np.arange(N) < n


def _refine_biases(target: Target, flights, params, gain: float, smooth_s: float) -> Target:
    rs = [bias_residuals(f, target, params)[0] for f in flights]
    r = np.nanmean(np.stack(rs), axis=0) if rs else np.zeros((target.steps, 6))
    r = np.where(np.isfinite(r), r, 0.0)
    k = max(1, int(round(smooth_s / target.dt)) | 1)
    if k > 1:
        ker = np.ones(k) / k
        pad = np.pad(r, ((k // 2, k // 2), (0, 0)), mode="edge")
        r = np.stack([np.convolve(pad[:, j], ker, mode="valid") for j in range(6)], axis=1)
    b = target.biases.copy() if target.biases is not None else np.zeros((target.steps + 1, 6))
    b[:-1] += gain * r
    b[-1] = b[-2]
    return Target(target.x, target.u, target.dt, b, target.name, target.kind)


@dataclass(frozen=True, eq=False)
class ImprovementResult:
    """Flights per round (round 0 = the first autonomous flights) and the measures."""

    rounds: tuple[tuple[FlightResult, ...], ...]
    rms_pos_by_round_m: tuple[float, ...]
    rms_hover_by_round_m: tuple[float, ...]
    crashed_by_round: tuple[bool, ...]
    models: tuple

    def metrics(self) -> dict:
        return {"rms_pos_by_round_m": list(self.rms_pos_by_round_m),
                "rms_hover_dev_by_round_m": list(self.rms_hover_by_round_m),
                "crashed_by_round": list(self.crashed_by_round),
                "improvement_fraction": (1.0 - self.rms_pos_by_round_m[-1]
                                         / self.rms_pos_by_round_m[0])
                if len(self.rms_pos_by_round_m) > 1 else 0.0}


def improve(first: ManeuverResult, model, corpus: list | None = None, *, rounds: int = 2,
            mode: str = "biases", gain: float = 1.0, smooth_s: float = 0.25,
            new_weight: float = 3.0, config: FlightConfig | None = None,
            target_provider: TargetProvider | None = None,
            progress: Callable[[str], None] | None = None) -> ImprovementResult:
    """Model-improvement rounds after ``first`` (a :func:`run_maneuver` result with its
    learned arm); ``model`` the corpus ``BodyAccelModel``, ``corpus`` its logs."""
    if first.learned is None:
        raise ValueError("improve: the first run has no learned arm")
    if mode not in ("biases", "refit"):
        raise ValueError(f"mode: {mode!r}, expected 'biases' or 'refit'")
    if mode == "refit" and corpus is None:
        raise ValueError("improve: mode 'refit' needs the corpus logs")
    say = progress or (lambda s: None)
    cfg = config or FlightConfig()
    prov = target_provider or learned_provider
    arm = first.learned
    ref = first.reference
    seeds = first.seeds
    flights = [tuple(arm.flights)]
    models = [model]
    new_logs: list = []
    cur = model
    tgt, p = arm.target, arm.model
    for r in range(1, rounds + 1):
        if mode == "biases":
            # data flights on their own seeds (never the reported ones): the wind differs
            data = [fly(tgt, p, arm.weights, config=cfg, seed=DATA_SEED + 100 * r + int(s),
                        reference=ref.x) for s in seeds]
            say(f"{first.name}: improvement round {r}: biases from {len(data)} data flights")
            tgt = _refine_biases(tgt, data, p, gain, smooth_s)
            models.append(tgt.biases)
        else:
            new_logs += [strip(f.log) for f in flights[-1] if f.log.n_samples > 40]
            say(f"{first.name}: improvement round {r}: refit on the corpus + "
                f"{len(new_logs)} autonomous flights")
            cur = refit(cur, corpus, new_logs, new_weight=new_weight).model
            models.append(cur)
            say(f"{first.name}: improvement round {r}: learning the target with the new model")
            used = [lg for lg, o in zip(first.demos, first.extra.get(
                "demos_completed", [True] * len(first.demos)), strict=True) if o]
            tgt, p = prov(used, cur, first.name)
        out = []
        for s in seeds:
            say(f"{first.name}: improvement round {r}: flight, seed {s}")
            out.append(fly(tgt, p, arm.weights, config=cfg, seed=int(s), reference=ref.x,
                           hover_point=ref.x[0, 0:3]))
        flights.append(tuple(out))
    rms = tuple(float(np.mean([f.rms_pos_m for f in fl])) for fl in flights)
    hov = tuple(float(np.mean([f.rms_hover_dev_m for f in fl])) for fl in flights)
    cr = tuple(any(f.failed for f in fl) for fl in flights)
    return ImprovementResult(tuple(flights), rms, hov, cr, tuple(models))
