"""What limits the learned tic-toc: the controller's settings, or its model?

Run: ``python benchmarks/tictoc_limits.py [--library]`` (about 3 min; ``--library`` adds
the vs-expert library with the rotor-lag model refitted on corpus + each maneuver's
demonstrations, about 10 min more).

1. The learned tic-toc (5 demonstrations, seed 0; §5.2 weights, 10 trials) flown on world
   seeds 0-2 with the default settings and with one change each: weights scaled (pitch
   error ×4, ×16; all attitude errors ×4; rates ×4; Δu ×¼, ×4; position ×¼), 3 DDP
   iterations per tick, a 1 s or 3 s horizon, calm air, the true state instead of the
   EKF. Printed: RMS attitude and position error to the target.
2. The same controller flying the target on its own model as the plant (no noise).
3. Along the flown tic-toc (seed 0), the rotor-lag model's one-step error in the angular
   acceleration (rad/s², per axis) without and with the target's β_t; the fraction of
   samples with |u_4| > 0.8 in the corpus and in the demonstrations; the error without β
   of the model refitted on corpus + the tic-toc's demonstrations.
4. (``--library``) every vs-expert maneuver flown with the corpus model and with the model
   refitted on corpus + that maneuver's demonstrations (§3: "collect data from the flight
   regimes specific to this maneuver").

Last, a JSON object with the four parts. Quoted in docs/experiments.md ("Findings of the
latest runs (17b9ce9)").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings

import numpy as np

from aerobat.control import RecedingHorizonController
from aerobat.control.cost import HELI_FEATURES
from aerobat.control.reward import RewardWeights
from aerobat.experiments.autonomous import (
    FlightConfig,
    attitude_errors,
    controller_reference,
    extend_past_end,
    fly,
    planning_problem,
)
from aerobat.experiments.maneuver import _rms_att_to, _rms_to, run_maneuver
from aerobat.experiments.models import corpus_logs, crude_model
from aerobat.model.rotor_lag import fit_rotor_lag, lag_step_into
from aerobat.sim.wind import WindConfig

GROUPS = {"att": ("roll_error", "pitch_error", "yaw_error"),
          "rates": ("roll_rate", "pitch_rate", "yaw_rate"),
          "du": ("du1_lateral", "du2_longitudinal", "du3_tail", "du4_collective"),
          "pos": ("north", "east", "down")}
WEIGHT_VARIANTS = (("pitch_error", 4), ("pitch_error", 16), ("att", 4), ("rates", 4),
                   ("du", 0.25), ("du", 4), ("pos", 0.25))


def _scaled(w: RewardWeights, key: str, f: float) -> RewardWeights:
    names = GROUPS.get(key, (key,))
    v = w.values.copy()
    v[[HELI_FEATURES.index(n) for n in names]] *= f
    return RewardWeights(v, w.terminal_factor)


def _self_plant(tgt, arm, lag, cfg) -> float:
    """RMS attitude error (rad) of the controller flying ``tgt`` on its own model."""
    plan = extend_past_end(tgt, int(round(cfg.horizon_s * cfg.rate_hz)))
    xr, b = controller_reference(plan, lag)
    dyn, cost = planning_problem(plan, arm.model, arm.weights, lag)
    ctrl = RecedingHorizonController(dyn, cost, cfg.receding(), u_lower=-np.ones(4),
                                     u_upper=np.ones(4))
    ctrl.reset()
    x, xs, out = xr[0].copy(), [xr[0, :13].copy()], np.empty(19)
    pc, pl = arm.model.to_array(), lag.to_array()
    for k in range(tgt.steps):
        ctrl.tick(x, index=k, t=k * tgt.dt)
        u = np.asarray(ctrl.policy(x), float)
        ctrl.apply(u)
        lag_step_into(x, u, pc, pl, tgt.dt, b[k], out)
        x = out.copy()
        xs.append(x[:13].copy())
    a = attitude_errors(np.array(xs)[:, 3:7], tgt.x[:len(xs), 3:7])
    return float(np.sqrt(np.mean(a * a)))


def _prediction_errors(flight, tgt, arm, lag) -> dict:
    """One-step angular-acceleration error (rad/s², RMS per axis) along ``flight``."""
    _, b = controller_reference(tgt, lag)
    X, U = flight.x_true, flight.u
    n = min(U.shape[0], tgt.steps)
    pc, pl, dt = arm.model.to_array(), lag.to_array(), tgt.dt
    zf, vf, out = X[0, 10:13].copy(), tgt.u[0, :3].copy(), np.empty(19)
    e0, eb, acc = [], [], []
    for k in range(n):
        x = np.concatenate([X[k], zf, vf])
        a = (X[k + 1, 10:13] - X[k, 10:13]) / dt
        for bias, sink in ((np.zeros(6), e0), (b[k], eb)):
            lag_step_into(x, U[k], pc, pl, dt, bias, out)
            sink.append(a - (out[10:13] - X[k, 10:13]) / dt)
        acc.append(a)
        zf += lag.alpha * (X[k, 10:13] - zf)
        vf += lag.alpha * (U[k, :3] - vf)

    def rms(v):
        return [float(c) for c in np.sqrt(np.mean(np.square(v), axis=0))]
    e0 = np.array(e0)
    u4 = U[:n, 3]

    def corr(x):
        return [float(np.corrcoef(x, e0[:, i])[0, 1]) for i in range(3)]
    return {"signal_radps2": rms(acc), "without_beta_radps2": rms(e0),
            "with_beta_radps2": rms(eb), "corr_with_u4": corr(u4),
            "corr_with_u4_squared": corr(u4 * u4)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", action="store_true")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*excluded as an outlier.*")
    model, corpus = crude_model(), corpus_logs(6.0, 0)
    lag = fit_rotor_lag(corpus)
    cfg = FlightConfig()
    r = run_maneuver("tictoc", model, n_demos=5, seeds=(0,), demo_seed=0, tuning_trials=10,
                     config=cfg, lag=lag, handcoded=False)
    arm, tgt = r.learned, r.learned.target

    def flights(w, c):
        res = [fly(tgt, arm.model, w, config=c, seed=s, reference=r.reference.x, lag=lag)
               for s in (0, 1, 2)]
        return {"att_to_target_rad": float(np.mean([_rms_att_to(f.x_true, tgt.x) for f in res])),
                "pos_to_target_m": float(np.mean([_rms_to(f.x_true, tgt.x) for f in res]))}

    variants = {"default": flights(arm.weights, cfg)}
    for key, f in WEIGHT_VARIANTS:
        variants[f"{key} x{f:g}"] = flights(_scaled(arm.weights, key, f), cfg)
    for label, c in (("3 iterations per tick", dataclasses.replace(cfg, iterations_per_tick=3)),
                     ("horizon 1 s", dataclasses.replace(cfg, horizon_s=1.0)),
                     ("horizon 3 s", dataclasses.replace(cfg, horizon_s=3.0)),
                     ("calm air", dataclasses.replace(
                         cfg, wind=WindConfig(steady_mps=(0.0, 0.0, 0.0), turbulence=0.0))),
                     ("true state", dataclasses.replace(cfg, estimator="perfect"))):
        variants[label] = flights(arm.weights, c)
    for k, v in variants.items():
        print(f"{k:24s} att to target {v['att_to_target_rad']:.3f} rad, pos to target "
              f"{v['pos_to_target_m']:.3f} m", flush=True)
    own = _self_plant(tgt, arm, lag, cfg)
    print(f"on its own model as the plant: att to target {own:.3f} rad", flush=True)
    pred = _prediction_errors(arm.flights[0], tgt, arm, lag)
    refit = fit_rotor_lag(list(corpus) + list(r.demos))  # §3: + this maneuver's data
    pred["without_beta_refit_radps2"] = _prediction_errors(
        arm.flights[0], tgt, arm, refit)["without_beta_radps2"]
    def above(logs) -> float:
        return float(np.mean(np.abs(np.concatenate([lg.u[:, 3] for lg in logs])) > 0.8))
    big = {"corpus": above(corpus), "demonstrations": above(r.demos)}
    p1 = {k: np.round(v, 1) for k, v in pred.items()}
    print(f"one-step angular error (rad/s², roll/pitch/yaw): signal {p1['signal_radps2']}, "
          f"without β {p1['without_beta_radps2']}, with β {p1['with_beta_radps2']}, "
          f"without β refitted with the demonstrations {p1['without_beta_refit_radps2']}; "
          f"|u4| > 0.8: corpus {big['corpus']:.3f}, demonstrations "
          f"{big['demonstrations']:.3f}; correlation of the error (without β) with u4 "
          f"{np.round(pred['corr_with_u4'], 2)}, with u4² "
          f"{np.round(pred['corr_with_u4_squared'], 2)}", flush=True)
    out = {"variants": variants, "own_model_att_to_target_rad": own, "prediction": pred,
           "collective_above_0.8": big}
    if args.library:
        from aerobat.experiments.cli import EXPERIMENTS

        lib: dict = {}
        for man in EXPERIMENTS["vs-expert"]:
            d = run_maneuver(man, model, n_demos=5, seeds=(), demo_seed=0, tuning_trials=0,
                             handcoded=False, learned=False).demos
            row = {}
            refit = fit_rotor_lag(list(corpus) + list(d))
            for label, lg in (("corpus", lag), ("corpus+demos", refit)):
                m = run_maneuver(man, model, n_demos=5, seeds=range(5), demo_seed=0,
                                 tuning_trials=10, config=cfg, lag=lg, handcoded=False).metrics()
                row[label] = {"pos_m": m["rms_pos_autonomous_m"],
                              "att_to_target_rad": m["rms_att_to_target_autonomous_rad"],
                              "not_flown": m["maneuver_not_flown_autonomous"]}
            lib[man] = row
            print(f"{man:22s} " + " | ".join(
                f"{k}: {v['pos_m']:.2f} m, {v['att_to_target_rad']:.2f} rad"
                f"{' (not flown)' if v['not_flown'] else ''}" for k, v in row.items()),
                flush=True)
        out["library"] = lib
        out["library_mean_pos_m"] = {k: float(np.mean([v[k]["pos_m"] for v in lib.values()]))
                                     for k in ("corpus", "corpus+demos")}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
