"""Does the rotor's moment scale with the collective? The fit, and what it predicts off the corpus.

Run: ``python benchmarks/collective_scaling.py [--minutes 6] [--maneuvers tictoc flips ...]``
(about a minute with the caches warm).

1. **The world**, for the record (the learning side never reads it): the main rotor's
   moment per flap angle (N m/rad, the simulator's diagnostics at the hover state with the
   collective servo moved), and the roll and pitch acceleration in the first 0.1 s after
   a 0.2 lateral / longitudinal stick step from trimmed hover, per unit stick, with the
   collective held at each value.
2. **The fit** on the experiments' corpus (:func:`aerobat.experiments.models.corpus_logs`,
   the logged estimate): :func:`aerobat.model.rotor_lag.fit_rotor_lag` without the
   collective scaling (κ = 0) and with it; κ and R² per axis.
   The same step response of each fitted model (two 20 Hz steps from rest with the hover
   sticks): what the planner believes the stick does at each collective.
3. **Off the corpus**: both models' one-step angular-acceleration error (20 Hz, the same
   regression target as the fit) on the pilot's five demonstrations of each maneuver,
   which neither model was fitted on and no controller flew: RMS (rad/s²) and R² per
   axis, and the collective's 5-95 % range there.

Prints a table per part and last a JSON object. Quoted in docs/model.md ("Rotor lag").
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from aerobat.experiments.maneuver import _completed
from aerobat.experiments.models import corpus_logs
from aerobat.model.rotor_lag import fit_rotor_lag, rotor_series
from aerobat.pilot.demonstrate import demonstrations, intended_for


def world_authority() -> dict:
    """Part 1 (the simulator, not the learning side)."""
    from aerobat.sim.dynamics import diagnostics
    from aerobat.sim.rollout import rollout
    from aerobat.sim.state import I_A1, I_B1, I_SERVO_COLL, full_state
    from aerobat.sim.trim import trim_hover

    tr = trim_hover()
    rows = []
    for u4 in (-1.0, -0.5, 0.0, 0.46, 1.0):
        xf = full_state()
        xf[I_SERVO_COLL] = u4
        u = np.array([0.0, 0.0, 0.0, u4])
        d0 = diagnostics(xf, u)
        moments = []
        for idx, ax in ((I_B1, 0), (I_A1, 1)):
            x1 = xf.copy()
            x1[idx] += 0.02
            moments.append((diagnostics(x1, u).moment_body[ax] - d0.moment_body[ax]) / 0.02)
        acc = []
        for ax in (0, 1):
            w = []
            for step in (0.0, 0.2):
                U = np.tile(np.asarray(tr.u, float), (40, 1))
                U[:, 3] = u4
                U[10:, ax] += step
                w.append(rollout(tr.x_full, U).x[:, 10 + ax])
            dw = w[1] - w[0]
            acc.append(float((dw[20] - dw[10]) / 0.1 / 0.2))
        rows.append({"collective": u4, "thrust_N": float(d0.main_thrust),
                     "moment_per_flap_Nm_rad": float(np.mean(moments)),
                     "roll_acc_per_stick": acc[0], "pitch_acc_per_stick": acc[1]})
    return {"rows": rows}


def model_authority(lag, hover=(0.014, -0.002, 0.0)) -> list[dict]:
    """Part 2's step response of ``lag``: roll and pitch acceleration (rad/s² per unit
    stick) over the first 0.1 s after a 0.2 stick step, from rest, at each collective."""
    rows = []
    for u4 in (-1.0, -0.5, 0.0, 0.46, 1.0):
        acc = []
        for ax in (0, 1):
            w_end = []
            for step in (0.0, 0.2):
                w, z, v = np.zeros(3), np.zeros(3), np.zeros(3)
                u = np.array([*hover, u4])
                u[ax] += step
                for _ in range(int(round(0.1 / lag.dt))):
                    wd = lag.predict(w[None], u[None], z[None], v[None])[0]
                    z = z + lag.alpha * (w - z)
                    v = v + lag.alpha * (u[:3] - v)
                    w = w + lag.dt * wd
                w_end.append(w[ax])
            acc.append(float((w_end[1] - w_end[0]) / 0.1 / 0.2))
        rows.append({"collective": u4, "roll_acc_per_stick": acc[0],
                     "pitch_acc_per_stick": acc[1]})
    return rows


def one_step_errors(lag, logs) -> dict:
    """RMS (rad/s²) and R² of ``lag``'s ω̇ prediction on ``logs`` (fit's own target)."""
    dt = lag.dt
    E, Y, U4 = [], [], []
    for lg in logs:
        w, us, z, v = rotor_series(lg, dt, lag.alpha)
        n = us.shape[0]
        y = (w[1:] - w[:-1]) / dt
        p = lag.predict(w[:n], us, z[:n], v[:n])
        E.append((y - p)[10:])
        Y.append(y[10:])
        U4.append(us[10:, 3])
    e, y, u4 = np.vstack(E), np.vstack(Y), np.concatenate(U4)
    return {"rms": [float(c) for c in np.sqrt(np.mean(e ** 2, axis=0))],
            "r2": [float(c) for c in 1.0 - e.var(axis=0) / y.var(axis=0)],
            "collective_5_95": [float(c) for c in np.percentile(u4, [5, 95])],
            "rate_error_open_loop": open_loop_rate_errors(lag, logs)}


def open_loop_rate_errors(lag, logs, horizons_s=(0.25, 0.5), every: int = 2) -> dict:
    """RMS body-rate error (rad/s, roll / pitch / yaw) of ``lag``'s angular equations run
    open loop on the logged sticks for each horizon, from every ``every``-th 20 Hz sample
    (rates, filters started from the log): what the controller's plan relies on."""
    dt = lag.dt
    H = [int(round(h / dt)) for h in horizons_s]
    err = {h: [] for h in H}
    for lg in logs:
        w, us, z, v = rotor_series(lg, dt, lag.alpha)
        n = us.shape[0]
        for t0 in range(10, n - max(H), every):
            wk, zk, vk = w[t0].copy(), z[t0].copy(), v[t0].copy()
            for k in range(max(H)):
                uk = us[t0 + k]
                wd = lag.predict(wk[None], uk[None], zk[None], vk[None])[0]
                zk = zk + lag.alpha * (wk - zk)
                vk = vk + lag.alpha * (uk[:3] - vk)
                wk = wk + dt * wd
                if k + 1 in err:
                    err[k + 1].append(wk - w[t0 + k + 1])
    return {f"{h * dt:g}s": [float(c) for c in np.sqrt(np.mean(np.square(err[h]), axis=0))]
            for h in H}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=6.0, help="corpus length (min)")
    ap.add_argument("--maneuvers", nargs="+",
                    default=["tictoc", "flips", "rolls", "snap_roll", "loop", "hover"])
    args = ap.parse_args(argv)

    world = world_authority()
    print("1. the world (simulator): rotor moment per flap angle and the first 0.1 s of "
          "angular acceleration per unit stick")
    print(f"{'collective':>10} {'thrust N':>9} {'N m/rad':>8} {'roll':>7} {'pitch':>7}")
    for r in world["rows"]:
        print(f"{r['collective']:10.2f} {r['thrust_N']:9.1f} {r['moment_per_flap_Nm_rad']:8.1f}"
              f" {r['roll_acc_per_stick']:7.1f} {r['pitch_acc_per_stick']:7.1f}")

    corpus = corpus_logs(args.minutes)
    flat = fit_rotor_lag(corpus)
    scaled = fit_rotor_lag(corpus, collective_scaling=True)
    print("\n2. the fit on the corpus (roll, pitch, yaw)")
    print(f"   κ = 0:      R² {np.round(flat.r2, 3)}")
    print(f"   κ fitted:   R² {np.round(scaled.r2, 3)}, κ {np.round(scaled.kappa, 3)}")
    auth = {"flat": model_authority(flat), "scaled": model_authority(scaled)}
    print("   first 0.1 s of roll / pitch acceleration per unit stick (rad/s²), as part 1")
    print(f"   {'collective':>10} {'world':>13} {'κ = 0':>13} {'κ fitted':>13}")
    def pair(r):
        return f"{r['roll_acc_per_stick']:6.1f}/{r['pitch_acc_per_stick']:<6.1f}"

    for r, a, b in zip(world["rows"], auth["flat"], auth["scaled"], strict=True):
        print(f"   {r['collective']:10.2f} {pair(r)} {pair(a)} {pair(b)}")
    out = {"world": world,
           "corpus": {"r2_flat": list(flat.r2), "r2_scaled": list(scaled.r2),
                      "kappa": list(scaled.kappa), "authority": auth,
                      "flat": one_step_errors(flat, corpus),
                      "scaled": one_step_errors(scaled, corpus)},
           "demonstrations": {}}
    print("\n3. one-step ω̇ error on the pilot's demonstrations (rad/s² RMS; R²), "
          "roll / pitch / yaw")
    for man in args.maneuvers:
        logs = [lg for lg in demonstrations(intended_for(man), 15, 0) if _completed(lg)][:5]
        a, b = one_step_errors(flat, logs), one_step_errors(scaled, logs)
        out["demonstrations"][man] = {"flat": a, "scaled": b}
        lo, hi = a["collective_5_95"]
        print(f"   {man:<12} u4 {lo:+.2f}..{hi:+.2f}   κ = 0: "
              f"{'/'.join(f'{c:.1f}' for c in a['rms'])} "
              f"({'/'.join(f'{c:.2f}' for c in a['r2'])})   κ fitted: "
              f"{'/'.join(f'{c:.1f}' for c in b['rms'])} "
              f"({'/'.join(f'{c:.2f}' for c in b['r2'])})")
        for h in a["rate_error_open_loop"]:
            print(f"   {'':<12} open loop {h}: rate error rad/s κ = 0 "
                  f"{'/'.join(f'{c:.2f}' for c in a['rate_error_open_loop'][h])}   κ fitted "
                  f"{'/'.join(f'{c:.2f}' for c in b['rate_error_open_loop'][h])}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
