"""Why a learned target can be further from the intent than the best demonstration.

Run: ``python benchmarks/target_vs_demos.py [split_s snap_roll stall_turn_pirouette loop
flips] [--seed 0] [--n 5]`` (about 10 s per maneuver).

For each maneuver: the first ``n`` completed demonstrations of ``--seed`` (as
``aerobat experiment vs-expert`` flies them), trajectory learning (§4) with the library's
priors, and the learned target's error to the pilot's intent decomposed:

* ``equal_time_m``: RMS position distance at equal time index (what the experiments report
  for the target, ``rms_pos_target_to_intent_*``);
* ``timing_s``: the target's timing error, the intent time its samples stand for minus
  their hidden time (the learner's alignment of each demonstration sample to a hidden
  step, composed with the pilot's true warp of that sample, averaged over the
  demonstrations), RMS s;
* ``warped_m``: the RMS distance with that timing error removed (the target's shape);
* ``shared_m``: the demonstrations' *shared* deviation, the mean over the demonstrations of
  each one's position deviation from the intent at its true warp, placed on the hidden
  grid by the learner's alignment, RMS m: what averaging cannot remove;
* ``warped_ned_m`` / ``shared_ned_m``: the same two per world axis (north, east, down; the
  library's vertical planes are north-down, so east is across the plane);
* ``demos_m``: each demonstration's RMS position error at its true warp (the experiments'
  ``rms_pos_demos_m``).

The intent and the true warp are what the learning side never sees: an evaluation. JSON
last: ``{maneuver: {equal_time_m, timing_s, warped_m, shared_m, demos_m}}``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

DEFAULT = ("split_s", "snap_roll", "stall_turn_pirouette", "loop", "flips")


def _rms(v: np.ndarray) -> float:
    """RMS over rows of ``v`` (n,) or of its rows' norms (n, k), NaN rows skipped."""
    sq = v * v
    return float(np.sqrt(np.nanmean(sq.sum(axis=-1) if v.ndim > 1 else sq)))


def decompose(name: str, model, n: int = 5, seed: int = 0) -> dict:
    """The decomposition of the module docstring for one maneuver."""
    from aerobat.experiments.maneuver import _completed
    from aerobat.experiments.targets import learn
    from aerobat.pilot.demonstrate import demonstrations, deviation, intended_for, interp_states

    it = intended_for(name)
    demos = [lg for lg in demonstrations(it, n, seed) if _completed(lg)]
    if len(demos) < n:  # the pilot crashed some: more attempts (prefix-stable seeding)
        demos = [lg for lg in demonstrations(it, 3 * n, seed) if _completed(lg)][:n]
    lt = learn(demos, model, name)
    H, dt = lt.x.shape[0], float(lt.dt)
    timing = [[] for _ in range(H)]
    shared = [[] for _ in range(H)]
    for k, lg in enumerate(demos):
        t_log = np.asarray(lg.t, float)
        tau_true = np.asarray(lg.extras["truth_tau_s"], float)
        dev = np.asarray(lg.extras["x_true"])[:, 0:3] - interp_states(it, tau_true)[:, 0:3]
        t_k = np.asarray(lt.demo_t[k], float)
        tau_k = np.interp(t_k, t_log, tau_true)
        dev_k = np.stack([np.interp(t_k, t_log, dev[:, j]) for j in range(3)], axis=1)
        for i, h in enumerate(np.asarray(lt.taus[k], int)):
            if 0 <= h < H:
                timing[h].append(tau_k[i] - it.t[0] - h * dt)
                shared[h].append(dev_k[i])
    e = np.array([np.mean(v) if v else np.nan for v in timing])
    m = np.array([np.mean(v, axis=0) if v else np.full(3, np.nan) for v in shared])
    t_h = np.arange(H) * dt
    span = float(it.t[-1] - it.t[0])
    at_h = interp_states(it, it.t[0] + np.clip(t_h, 0.0, span))
    at_w = interp_states(it, it.t[0] + np.clip(t_h + np.nan_to_num(e), 0.0, span))
    w = lt.x[:, 0:3] - at_w[:, 0:3]
    return {"equal_time_m": _rms(lt.x[:, 0:3] - at_h[:, 0:3]), "timing_s": _rms(e),
            "warped_m": _rms(w), "shared_m": _rms(m),
            "warped_ned_m": [_rms(w[:, j]) for j in range(3)],
            "shared_ned_m": [_rms(m[:, j]) for j in range(3)],
            "demos_m": [deviation(lg, it, alignment="true_warp").rms_position_m
                        for lg in demos]}


def main(argv=None) -> dict:
    from aerobat.experiments.models import crude_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("maneuvers", nargs="*", default=list(DEFAULT))
    ap.add_argument("--seed", type=int, default=0, help="demonstrations' seed")
    ap.add_argument("--n", type=int, default=5, help="demonstrations")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    model = crude_model()
    out = {m: decompose(m, model, a.n, a.seed) for m in a.maneuvers}
    print("| maneuver | target, equal time (m) | timing error (s, RMS) | target, timing removed "
          "(m; N / E / D) | demonstrations' shared deviation (m; N / E / D) | "
          "demonstrations (m) |")
    print("|---|---|---|---|---|---|")

    def ned(v):
        return " / ".join(f"{a:.2f}" for a in v)

    for m, r in out.items():
        print(f"| {m} | {r['equal_time_m']:.2f} | {r['timing_s']:.3f} | {r['warped_m']:.2f} "
              f"({ned(r['warped_ned_m'])}) | {r['shared_m']:.2f} ({ned(r['shared_ned_m'])}) | "
              f"{min(r['demos_m']):.2f}–{max(r['demos_m']):.2f} |")
    print(json.dumps({"format": "aerobat.bench.target_vs_demos/1", "seed": a.seed, "n": a.n,
                      "maneuvers": out, "seconds": time.perf_counter() - t0}))
    return out


if __name__ == "__main__":
    main()
