"""The apprenticeship-learning pipeline from Python, one stage per step.

What ``aerobat demo`` does, written out with the library's functions so that each stage
can be replaced: the crude model (§3), the expert's demonstrations, trajectory learning
(§4), the §5.2 reward weights and a receding-horizon DDP flight (§5) in wind and
turbulence with the onboard EKF. Run from a checkout::

    python examples/pipeline.py            # in-place flips: 6 min corpus, 5 demonstrations
    python examples/pipeline.py --quick    # 1 min corpus, 2 demonstrations (the tests)
    python examples/pipeline.py --maneuver rolls --seed 3

The learning side sees the world only through flight logs (``FlightLog``: ``t`` s, ``x``
(T, 13) the onboard estimate, ``u`` (T, 4) sticks). The pilot's intended trajectory is
read only at the end, to judge the flight: it is what no learner is given.
"""

from __future__ import annotations

import argparse

from aerobat.experiments import DEFAULT_DISTURBANCE_WALK
from aerobat.experiments.autonomous import FlightConfig, fly
from aerobat.experiments.maneuver import weights_for
from aerobat.experiments.models import QUICK_CORPUS, controller_lag, crude_model
from aerobat.experiments.targets import intended_target, learn, learned_target
from aerobat.pilot.demonstrate import demonstrations, deviation, intended_for


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maneuver", default="flips", help="a library maneuver (aerobat maneuvers)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="small corpus, 2 demonstrations")
    a = ap.parse_args(argv)

    # §3: the crude model, fitted on the expert's system-identification corpus (cached
    # under ~/.cache/aerobat), and the rotor state per axis the controller plans with
    corpus = ({"minutes": 1.0, "seed": a.seed, "corpus_config": QUICK_CORPUS} if a.quick
              else {"minutes": 6.0, "seed": a.seed})
    model = crude_model(**corpus)  # BodyAccelModel (coefficients with their units)
    lag = controller_lag("rotor-lag", **corpus)  # RotorLagModel, or None for "crude"

    # the expert: demonstrations of the maneuver, each a FlightLog of the onboard estimate
    # (the world's side: the pilot flies his intent imperfectly, in wind and turbulence)
    intent = intended_for(a.maneuver)
    logs = demonstrations(intent, 2 if a.quick else 5, a.seed)
    demos = [lg for lg in logs if lg.info.get("truth", {}).get("completed", True)]
    print(f"{len(demos)} of {len(logs)} demonstrations completed")

    # §4: the intended trajectory and the time-varying model along it, from the logs and
    # the maneuver's prior knowledge (in place, fixed heading, ...); pass priors=[...] to
    # learn() to give other knowledge (aerobat.maneuvers.priors)
    learned = learn(demos, model, a.maneuver)  # LearnedTrajectory: x, u, biases, warps
    target, params = learned_target(learned, name=a.maneuver)  # 20 Hz Target, model params

    # §5.2: weights that bring every feature to the same magnitude, then trials that move
    # the weight of the feature the flight overdoes most against the demonstrations
    config = FlightConfig(disturbance_walk=DEFAULT_DISTURBANCE_WALK)
    reference = intended_target(intent).x  # (M, 13): for judging only, never for control
    weights, tuning = weights_for(target, params, demos, trials=1 if a.quick else 4,
                                  config=config, reference=reference, lag=lag)

    # §5: receding-horizon DDP on the learned target, seeing only the EKF's estimate
    flight = fly(target, params, weights, config=config, seed=a.seed, reference=reference,
                 hover_point=reference[0, 0:3], lag=lag)
    # the demonstrations judged the same way (each after the pilot's own time warp)
    demo_rms = [deviation(lg, intent, alignment="true_warp").rms_position_m for lg in demos]
    out = {"maneuver": a.maneuver, "status": flight.status,
           "rms_pos_to_intent_m": flight.rms_pos_m,
           "rms_pos_demos_m": demo_rms,
           "tuning_trials": 0 if tuning is None else len(tuning.trials)}
    print(f"{a.maneuver}: flight {flight.status}, RMS position error to the intent "
          f"{flight.rms_pos_m:.2f} m; demonstrations "
          f"{', '.join(f'{v:.2f}' for v in demo_rms)} m")
    return out


if __name__ == "__main__":
    main()
