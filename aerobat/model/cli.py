"""Command-line commands of the model stage: ``learn-model`` and ``evaluate-model``.

:func:`add_commands` registers both on an ``argparse`` subparsers object; each
sets ``func`` to its handler ``handler(args) -> int``. Bad input raises
ValueError / FileNotFoundError with one line (naming the file), which the
``aerobat`` entry point prints and turns into exit status 2.

::

    aerobat learn-model LOGS... --out model.json [--heldout LOGS...]
        [--features paper|rich] [--criterion one-step|lagged] [--dt 0.05]
        [--states estimate|truth] [--add NEWLOGS... --new-weight W]
    aerobat evaluate-model model.json LOGS... [--states ...] [--plot PNG]
"""

from __future__ import annotations

import argparse
import hashlib
import os

import numpy as np

from aerobat.io_utils import check_output_file

__all__ = ["add_commands", "cmd_evaluate_model", "cmd_learn_model", "coefficient_table"]


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def coefficient_table(model) -> str:
    """Plain-text table of a model's coefficients with standard errors and units."""
    lines = [f"{'eq':<3} {'term':<12} {'paper':<5} {'value':>11} {'std err':>10}  unit",
             "-" * 62]
    for c in model.coefficients():
        lines.append(f"{c['equation']:<3} {c['term']:<12} {c['paper_name']:<5} "
                     f"{c['value']:11.4g} {c['std_error']:10.3g}  {c['unit']}")
    lines.append("noise std: " + ", ".join(
        f"{eq} {v:.3g}" for eq, v in zip(("ax", "ay", "az", "wx", "wy", "wz"),
                                         model.noise_std, strict=True)))
    return "\n".join(lines)


def _load_logs(paths):
    from aerobat.logs import load

    return [load(p) for p in paths]


def _split(logs, names, fraction):
    """Fit on the first ``1 - fraction`` of each log, hold out the rest."""
    fit, held, fn, hn = [], [], [], []
    for log, name in zip(logs, names, strict=True):
        tc = log.t[0] + (1.0 - fraction) * log.duration
        fit.append(log.slice_time(log.t[0], tc))
        held.append(log.slice_time(tc, log.t[-1]))
        fn.append(f"{name}[:{1 - fraction:.0%}]")
        hn.append(f"{name}[{1 - fraction:.0%}:]")
    return fit, held, fn, hn


def cmd_learn_model(args: argparse.Namespace) -> int:
    """``learn-model``: fit, print the coefficient and held-out error tables, write JSON."""
    from aerobat.model.baseline import fit_baseline
    from aerobat.model.evaluate import evaluate, format_table
    from aerobat.model.fit import FitOptions, check_log, fit_model
    from aerobat.model.io import save_model

    if not (0.0 <= args.holdout_fraction < 1.0):
        raise ValueError(f"--holdout-fraction: {args.holdout_fraction} must be in [0, 1)")
    if not args.new_weight > 0:
        raise ValueError(f"--new-weight: {args.new_weight} must be > 0")
    opts = FitOptions(features=args.features, dt=args.dt, criterion=args.criterion,
                      states=args.states, window_s=args.window)
    paths = list(args.logs) + list(args.add or [])
    check_output_file(args.out, "--out", inputs=paths + list(args.heldout or []))
    if not os.fspath(args.out).endswith(".json"):
        raise ValueError(f"--out: {args.out!r} must end in .json (a model file)")
    logs = _load_logs(paths)
    for path, lg in zip(paths, logs, strict=True):  # before any split: name the file itself
        check_log(lg, path, model_dt=opts.dt,
                  states=lg.extras.get("x_true") if args.states == "truth" else None)
    weights = [1.0] * len(args.logs) + [float(args.new_weight)] * len(args.add or [])
    records = [{"file": os.path.abspath(p), "sha256": _sha256(p), "duration_s": lg.duration,
                "source": lg.source, "maneuver": lg.maneuver} for p, lg in zip(paths, logs,
                                                                                strict=True)]
    held, held_names = [], []
    if args.heldout:
        held, held_names = _load_logs(args.heldout), list(args.heldout)
        fit_logs, fit_names = logs, paths
    elif args.holdout_fraction > 0:
        fit_logs, held, fit_names, held_names = _split(logs, paths, args.holdout_fraction)
        for r in records:
            r["portion"] = f"first {1 - args.holdout_fraction:.0%}"
    else:
        fit_logs, fit_names = logs, paths
    res = fit_model(fit_logs, opts, names=fit_names, weights=weights, data_records=records)
    model = res.model
    print(f"fitted {model.name} on {len(fit_logs)} log(s), "
          f"{model.fit_info['duration_s']:.1f} s of flight, in {res.seconds:.2f} s")
    print(coefficient_table(model))
    for w in res.diagnostics.get("warnings", []):
        print(f"warning: {w}")
    if held:
        states = [lg.extras["x_true"] if args.states == "truth" else lg.x for lg in fit_logs]
        base = fit_baseline(fit_logs, dt=args.dt, states=states, diff=opts.differentiator(),
                            weights=weights)
        reps = [evaluate(m, held, names=held_names, states=args.states) for m in (model, base)]
        print(f"held-out simulated errors (RMS over windows) on {len(held)} log(s):")
        print(format_table(reps))
    save_model(model, args.out)
    print(f"model written to {args.out}")
    return 0


def cmd_evaluate_model(args: argparse.Namespace) -> int:
    """``evaluate-model``: print the error table of a model file on logs; optional plot."""
    from aerobat.model.evaluate import acceleration_errors, evaluate, format_table
    from aerobat.model.io import load_model

    if not (np.isfinite(args.plot_horizon) and args.plot_horizon > 0):
        raise ValueError(f"--plot-horizon: {args.plot_horizon} s must be positive")
    if args.plot:
        check_output_file(args.plot, "--plot", inputs=[args.model, *args.logs])
    model = load_model(args.model)
    logs = _load_logs(args.logs)
    horizons = tuple(args.horizons)
    if any(not (h > 0 and np.isfinite(h)) for h in horizons):
        raise ValueError(f"--horizons: {horizons} must be positive")
    rep = evaluate(model, logs, names=args.logs, horizons=horizons, states=args.states)
    empty = [h for h in horizons if not rep.n_windows.get(f"{h:g}s")]
    if empty:  # a table of NaN would read as a result
        longest = max(lg.duration for lg in logs)
        raise ValueError(f"--horizons: no window of {empty[0]:g} s fits in the logs "
                         f"(longest {longest:.3g} s) at the model's step {model.dt:g} s")
    print(f"{args.model}: {model.name}, dt {model.dt:g} s, on {len(logs)} log(s)")
    print(format_table([rep]))
    acc = acceleration_errors(model, logs, names=args.logs, states=args.states)
    print("acceleration RMS error (target RMS): " + ", ".join(
        f"{eq} {acc['all'][eq]:.3g} ({acc['target_rms'][eq]:.3g})" for eq in acc["all"]))
    if args.plot:
        from aerobat.io_utils import atomic_write
        from aerobat.model.evaluate import plot_predictions

        fig = plot_predictions(model, logs[0], horizon_s=args.plot_horizon, states=args.states)
        atomic_write(args.plot, lambda f: fig.savefig(f, format="png", dpi=110))
        print(f"figure written to {args.plot}")
    return 0


def add_commands(subparsers) -> None:
    """Register ``learn-model`` and ``evaluate-model`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "learn-model", help="fit the §3 body-frame acceleration model to flight logs",
        description="Fit the crude body-frame acceleration model (§3) to flight logs by "
        "linear regression on centred Savitzky-Golay accelerations; print the coefficient "
        "table and the held-out simulated-error table (learned vs the naive linear "
        "Euler-angle baseline); write the model as JSON.")
    p.add_argument("logs", nargs="+", help="flight logs (.npz) to fit on")
    p.add_argument("--out", required=True, help="model file to write (.json)")
    p.add_argument("--heldout", nargs="+", metavar="LOG",
                   help="held-out logs for the error table (default: the last "
                   "--holdout-fraction of each log)")
    p.add_argument("--holdout-fraction", type=float, default=0.2,
                   help="fraction of each log held out when no --heldout is given "
                   "(default 0.2; 0 disables)")
    p.add_argument("--features", choices=("paper", "rich"), default="paper",
                   help="feature set (default paper: the §3 block)")
    p.add_argument("--criterion", choices=("one-step", "lagged"), default="one-step",
                   help="one-step regression (paper) or the lagged multi-step criterion")
    p.add_argument("--dt", type=float, default=0.05, help="model step, s (default 0.05)")
    p.add_argument("--states", choices=("estimate", "truth"), default="estimate",
                   help="fit on the logged estimate (default) or extras x_true")
    p.add_argument("--window", type=float, default=0.11,
                   help="Savitzky-Golay window, s (default 0.11)")
    p.add_argument("--add", nargs="+", metavar="LOG",
                   help="further logs (e.g. autonomous flights) added with --new-weight")
    p.add_argument("--new-weight", type=float, default=1.0,
                   help="weight of the --add logs (default 1)")
    p.set_defaults(func=cmd_learn_model)

    p = subparsers.add_parser(
        "evaluate-model", help="simulated-error table of a model file on flight logs",
        description="Simulate a model file open loop from the logged states under the "
        "logged sticks and print its errors per state group at several horizons.")
    p.add_argument("model", help="model file (.json)")
    p.add_argument("logs", nargs="+", help="flight logs (.npz)")
    p.add_argument("--horizons", type=float, nargs="+", default=[0.1, 0.5, 1.0, 2.0],
                   help="horizons, s (default 0.1 0.5 1 2)")
    p.add_argument("--states", choices=("estimate", "truth"), default="estimate",
                   help="compare with the logged estimate (default) or extras x_true")
    p.add_argument("--plot", metavar="PNG", help="plot predicted against actual (first log)")
    p.add_argument("--plot-horizon", type=float, default=1.0,
                   help="horizon of the plotted predictions, s (default 1)")
    p.set_defaults(func=cmd_evaluate_model)
