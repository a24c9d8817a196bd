"""Is the learned time-varying model's bias β_t in the world? Residuals of f_t along flights.

Run: ``python benchmarks/bias_consistency.py [--maneuvers flips rolls tictoc]
[--controller-model rotor-lag|crude] [--walk 0] [--seeds 5]``.

For each maneuver: the learned arm as ``aerobat experiment`` prepares it (cached corpus
model, 5 demonstrations of seed 0, trajectory learning, 10 §5.2 trials), flown with the
disturbance observer at ``--walk`` (default 0: off, so the flights feel f_t alone) on
world seeds 20000 + s (the model-improvement data seeds, never a reported one). Along each
flight the one-step residual of the controller's model f_t = f + b_t on the logged
estimate (:func:`aerobat.experiments.improve.bias_residuals`; body linear m/s², body
angular rad/s²) is averaged over the flights, and per axis regressed on the bias b_t the
controller planned with (:func:`aerobat.experiments.autonomous.controller_reference`:
β_t, and under the rotor-lag model its angular part recomputed so the target path is
feasible).

Reading the slope: 0 means the world has b_t (the residual does not follow it); −1 means
the world has none of it (the controller is told of an acceleration that is not there,
and the residual is −b_t).

With ``--controller-model crude`` (whose b_t is trajectory learning's β_t itself) it also
compares the flights' own model error, e = b_t + residual (what the world did beyond the
crude model), with the demonstrations' mean observed error on the same grid (each
demonstration's crude-model residual on the hidden grid,
``LearnedTrajectory.aligned_biases``, averaged over them): ``demo_vs_beta`` (is β_t
the demonstrations' error?) and ``flight_vs_demo`` (is the demonstrations' error the
flights'?), as correlation and slope.

Prints one table row per maneuver and axis and, last, a JSON object
``{maneuver: {axis: {slope, corr, bias_rms, resid_rms, ...}, "to_target_m": ...}}``.
Quoted in docs/experiments.md.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from aerobat.experiments.autonomous import FlightConfig, controller_reference, fly
from aerobat.experiments.improve import DATA_SEED, bias_residuals
from aerobat.experiments.maneuver import _rms_to, run_maneuver
from aerobat.experiments.models import controller_lag, crude_model
from aerobat.experiments.targets import learn, learned_target

AXES = ("lin x", "lin y", "lin z", "ang x", "ang y", "ang z")


def consistency(res: np.ndarray, bias: np.ndarray) -> dict:
    """Per axis: least-squares slope of ``res`` (N, 6) on ``bias`` (N, 6) through the
    origin, their correlation, and both RMS values (rows with a non-finite residual
    dropped)."""
    ok = np.all(np.isfinite(res), axis=1)
    out = {}
    for j, name in enumerate(AXES):
        r, b = res[ok, j], bias[ok, j]
        bb = float(b @ b)
        out[name] = {"slope": float(r @ b / bb) if bb > 0 else float("nan"),
                     "corr": float(np.corrcoef(r, b)[0, 1]) if bb > 0 else float("nan"),
                     "bias_rms": float(np.sqrt(np.mean(b ** 2))),
                     "resid_rms": float(np.sqrt(np.mean(r ** 2)))}
    return out


def demo_bias(lt, t_grid: np.ndarray) -> np.ndarray:
    """The demonstrations' mean observed crude-model error (N, 6) on ``t_grid`` (s, the
    learned trajectory's clock): the included demonstrations' biases on the hidden grid
    (``LearnedTrajectory.aligned_biases``) averaged per step, interpolated over steps none
    reached."""
    b = lt.aligned_biases()[np.asarray(lt.weights) > 0]
    k = np.any(np.isfinite(b[:, :, 0]), axis=0)
    with np.errstate(invalid="ignore"):
        mean = np.nanmean(b[:, k], axis=0)
    th = np.asarray(lt.t, float)[k]
    return np.stack([np.interp(t_grid, th, mean[:, j]) for j in range(6)], axis=1)


def _pair(a: np.ndarray, c: np.ndarray) -> tuple[float, float]:
    """Correlation of ``a`` with ``c`` and the slope of ``a`` on ``c`` (through 0)."""
    return float(np.corrcoef(a, c)[0, 1]), float(a @ c / (c @ c))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maneuvers", nargs="+", default=["flips", "rolls", "tictoc"])
    ap.add_argument("--controller-model", default="rotor-lag", choices=["rotor-lag", "crude"])
    ap.add_argument("--walk", type=float, default=0.0)
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args(argv)
    model = crude_model()
    lag = controller_lag(args.controller_model, None)
    cfg = FlightConfig(disturbance_walk=args.walk)
    out = {}
    print(f"controller model {args.controller_model}, observer W = {args.walk:g}; slope of "
          "the flights' residual on the planned bias (0: the world has it, -1: it has none)")
    extra = ("" if lag is not None else " demos' error RMS | its corr with β_t | flights' "
             "error RMS | flights' on demos': corr, slope |")
    print("| maneuver | axis | bias RMS | residual RMS | slope | corr |" + extra)
    print("|---|---|---|---|---|---|" + ("---|" * 4 if lag is None else ""))
    store = {}

    def provider(demos, m, name):
        store["lt"] = lt = learn(demos, m, name)
        return learned_target(lt, name=name)

    for man in args.maneuvers:
        r = run_maneuver(man, model, n_demos=5, seeds=[0], demo_seed=0, tuning_trials=10,
                         handcoded=False, config=cfg, lag=lag, target_provider=provider)
        arm, ref = r.learned, r.reference
        tg = arm.target
        flights = [fly(tg, arm.model, arm.weights, config=cfg, seed=DATA_SEED + s,
                       reference=ref.x, lag=lag) for s in range(args.seeds)]
        res = np.nanmean(np.stack([bias_residuals(f, tg, arm.model, lag)[0]
                                   for f in flights]), axis=0)
        bias = controller_reference(tg, lag)[1][: res.shape[0]]
        c = consistency(res, bias)
        if lag is None:  # b_t is β_t: compare the flights' own error with the demos'
            lt = store["lt"]
            ok = np.all(np.isfinite(res), axis=1)
            t_grid = float(np.asarray(lt.t)[0]) + np.arange(res.shape[0]) * tg.dt
            d = demo_bias(lt, t_grid)[ok]
            e = (bias + res)[ok]
            for j, name in enumerate(AXES):
                c[name]["demo_vs_beta"] = _pair(d[:, j], bias[ok, j])
                c[name]["flight_vs_demo"] = _pair(e[:, j], d[:, j])
                c[name]["demo_rms"] = float(np.sqrt(np.mean(d[:, j] ** 2)))
                c[name]["flight_error_rms"] = float(np.sqrt(np.mean(e[:, j] ** 2)))
        for name, v in c.items():
            line = (f"| {man} | {name} | {v['bias_rms']:.2f} | {v['resid_rms']:.2f} | "
                    f"{v['slope']:+.2f} | {v['corr']:+.2f} |")
            if "flight_vs_demo" in v:
                line += (f" {v['demo_rms']:.2f} | {v['demo_vs_beta'][0]:+.2f} | "
                         f"{v['flight_error_rms']:.2f} | {v['flight_vs_demo'][0]:+.2f}, "
                         f"{v['flight_vs_demo'][1]:+.2f} |")
            print(line, flush=True)
        c["to_target_m"] = float(np.mean([_rms_to(f.x_true, tg.x) for f in flights]))
        out[man] = c
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
