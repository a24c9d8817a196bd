"""Model improvement (§6.3): fly, add the flight's data, refit, fly again.

Round 0 flies the learned target with the corpus model. After every round the flights'
logs (the estimate the controller saw, at the simulation rate) join the corpus with weight
``new_weight`` (:func:`aerobat.model.fit.refit`, same fit options as the corpus model),
the crude model is refitted, and the target is learned again from the same demonstrations
with the new model (so that the biases β_t of f_t = f + β_t are consistent with the new
f); the §5.2 weights are kept from round 0. Reported: RMS position error to the intent
per round (mean over the seeds).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aerobat.experiments.autonomous import FlightConfig, FlightResult, fly
from aerobat.experiments.maneuver import ManeuverResult, TargetProvider, learned_provider
from aerobat.experiments.models import strip
from aerobat.model.fit import refit

__all__ = ["ImprovementResult", "improve"]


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


def improve(first: ManeuverResult, model, corpus: list, *, rounds: int = 2,
            new_weight: float = 3.0, config: FlightConfig | None = None,
            target_provider: TargetProvider | None = None,
            progress: Callable[[str], None] | None = None) -> ImprovementResult:
    """Model-improvement rounds after ``first`` (a :func:`run_maneuver` result with its
    learned arm); ``model`` the corpus ``BodyAccelModel``, ``corpus`` its logs."""
    if first.learned is None:
        raise ValueError("improve: the first run has no learned arm")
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
    for r in range(1, rounds + 1):
        new_logs += [strip(f.log) for f in flights[-1] if f.log.n_samples > 40]
        say(f"{first.name}: improvement round {r}: refit on the corpus + {len(new_logs)} "
            "autonomous flights")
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
