"""Command line of the trajectory stage: ``learn-trajectory``.

::

    aerobat learn-trajectory DEMOS... --model model.json --out traj.npz
        [--prior in-place|plane|heading|altitude|maneuver ...] [--rate 20]
        [--max-iter 30] [--no-drift] [--quiet]

Loads the demonstrations (flight logs) and the crude model (JSON), learns the trajectory
(:func:`aerobat.trajectory.em.learn_trajectory`) with a progress bar per EM iteration,
writes the learned-trajectory NPZ atomically and prints a summary.  Bad input raises
ValueError / FileNotFoundError with one line naming the file and the field (exit 2 through
the ``aerobat`` entry point); nothing is written then.
"""

from __future__ import annotations

import argparse
import os
import warnings

import numpy as np

from aerobat.trajectory import PRIOR_KINDS

__all__ = ["add_commands", "cmd_learn_trajectory"]


def _progress(quiet: bool, max_iter: int):
    """(rich Progress, per-iteration callback, finish(n_iterations)) or Nones if quiet."""
    if quiet:
        return None, None, None
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    prog = Progress(TextColumn("EM"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TextColumn("{task.fields[info]}"), TimeElapsedColumn(), transient=False)
    task = prog.add_task("learn", total=max_iter, info="")

    def cb(d: dict) -> None:
        prog.update(task, completed=d["iteration"],
                    info=f"log-lik {d['loglik']:.1f}  changed {d['changed']}"
                         + (f"  excluded {d['excluded']}" if d["excluded"] else ""))

    def finish(n: int) -> None:
        prog.update(task, total=max(n, 1), completed=n)

    return prog, cb, finish


def cmd_learn_trajectory(args: argparse.Namespace) -> int:
    """``learn-trajectory``: see the module docstring."""
    from aerobat.logs import load
    from aerobat.model.io import load_model
    from aerobat.trajectory.em import _params_of, learn_trajectory
    from aerobat.trajectory.learned import save
    from aerobat.trajectory.model import LearnOptions, prepare_demo, priors_from_kinds

    out = os.fspath(args.out)
    if not out.endswith(".npz"):
        raise ValueError(f"--out: {out!r} must end in .npz")
    from aerobat.io_utils import check_output_file

    check_output_file(out, "--out", inputs=[*args.demos, args.model])
    if len(args.demos) < 2:
        raise ValueError(f"DEMOS: need at least 2 demonstrations, got {len(args.demos)}")
    model = load_model(args.model)
    params = _params_of(model)
    try:
        opts = LearnOptions(rate_hz=args.rate, max_iter=args.max_iter, drift=not args.no_drift,
                            shared_drift=args.shared_drift)
    except ValueError as exc:
        raise ValueError(f"options: {exc}") from None
    logs = [load(f) for f in args.demos]
    demos = []
    for f, lg in zip(args.demos, logs, strict=True):
        if lg.rate_hz + 1e-9 < opts.rate_hz:
            raise ValueError(f"{f}: field 'rate_hz': {lg.rate_hz:g} Hz is below the learning "
                             f"rate {opts.rate_hz:g} Hz (--rate)")
        demos.append(prepare_demo(lg.t, lg.x, lg.u, opts.rate_hz, params.to_array(), f))
    names = sorted({lg.maneuver for lg in logs if lg.maneuver})
    kinds = list(dict.fromkeys(args.prior or []))
    if "maneuver" in kinds:
        from aerobat import maneuvers as M

        for f, lg in zip(args.demos, logs, strict=True):
            if lg.maneuver and lg.maneuver.strip().lower().replace("-", "_") not in M.MANEUVERS:
                raise ValueError(f"{f}: field 'maneuver': unknown maneuver {lg.maneuver!r} "
                                 f"(--prior maneuver needs a library maneuver; valid: "
                                 f"{', '.join(M.MANEUVERS)})")
    if "maneuver" in kinds and len(names) != 1:
        raise ValueError(f"--prior maneuver: the demonstrations name {len(names)} maneuvers "
                         f"({', '.join(names) or 'none'}), need exactly one")
    duration = float(np.mean([d.t[-1] for d in demos]))
    priors = priors_from_kinds(kinds, demos, duration, maneuver=names[0] if names else "")
    prog, cb, finish = _progress(args.quiet, opts.max_iter)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if prog is not None:
            with prog:
                lt = learn_trajectory(demos, params, priors, opts, names=args.demos,
                                      progress=cb)
                finish(lt.iterations)
        else:
            lt = learn_trajectory(demos, params, priors, opts, names=args.demos)
    for w in caught:
        if str(w.message) not in lt.messages:
            print(f"warning: {w.message}")
    save(lt, out)
    for m in lt.messages:
        print(m)
    print(f"{lt.n_demos} demonstrations ({int(np.sum(lt.weights > 0))} used), "
          f"{lt.t.size} hidden steps of {lt.dt * 1e3:.0f} ms, {lt.iterations} iterations "
          f"({'converged' if lt.converged else 'not converged'}), final log-likelihood "
          f"{lt.loglik[-1]:.1f}")
    print(f"{'demo':<40} {'used':>4} {'d1':>6} {'d2':>6} {'d3':>6} {'drift end m':>11}")
    for k, name in enumerate(lt.names):
        de = float(np.linalg.norm(lt.drift[k, min(lt.taus[k][-1], lt.t.size - 1)]))
        print(f"{os.path.basename(name)[:40]:<40} {'yes' if lt.weights[k] > 0 else 'no':>4} "
              f"{lt.d[k, 0]:6.3f} {lt.d[k, 1]:6.3f} {lt.d[k, 2]:6.3f} {de:11.2f}")
    print(f"learned trajectory written to {out}")
    return 0


def add_commands(subparsers) -> None:
    """Register ``learn-trajectory`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "learn-trajectory", help="learn the intended trajectory from several demonstrations",
        description="Learn the intended trajectory, the time alignment of every "
        "demonstration and a time-varying model f_t = f + beta_t (paper section 4: EM with "
        "an extended Kalman smoother and time warping).")
    p.add_argument("demos", nargs="+", metavar="DEMOS", help="demonstration flight logs (.npz)")
    p.add_argument("--model", required=True, help="crude model (JSON, 'paper' feature set)")
    p.add_argument("--out", required=True, help="learned trajectory to write (.npz)")
    p.add_argument("--prior", action="append", choices=PRIOR_KINDS, metavar="KIND",
                   help="prior knowledge, repeatable: in-place (median position), plane "
                   "(best vertical plane), heading (start heading), altitude (start "
                   "altitude +-1 m), maneuver (the library's priors of the logs' maneuver)")
    p.add_argument("--rate", type=float, default=20.0,
                   help="learning rate of the demonstrations, Hz (default 20, the "
                   "controller's grid; the hidden trajectory runs at twice this)")
    p.add_argument("--max-iter", type=int, default=30, help="maximum EM iterations (30)")
    p.add_argument("--no-drift", action="store_true", help="no per-demonstration drift")
    p.add_argument("--shared-drift", action="store_true",
                   help="one more drift shared by all demonstrations (the pilot's common "
                   "error; for many demonstrations of a maneuver with tight priors)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_learn_trajectory)
