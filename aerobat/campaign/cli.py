"""``aerobat campaign``: fly maneuvers × conditions × seeds and tabulate how they hold up.

    aerobat campaign --maneuvers flips tictoc airshow --seeds 20 \\
        --conditions robustness --out out/campaign [--executor local|ray]
        [--address ADDR] [--workers N] [--resume] [--quick]

``--conditions``: a conditions file (docs/reliability.md; :mod:`aerobat.campaign.conditions`)
or the name of a shipped one (``robustness``). Results go to ``--out`` cell by cell; a
campaign stopped at any moment continues with ``--resume``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aerobat.experiments import CONTROLLER_MODELS, DEFAULT_CONTROLLER_MODEL

__all__ = ["add_commands"]


def _table(summary: dict):
    from rich.table import Table

    t = Table(title=f"campaign: {summary['flights']} flights, {summary['seeds']} seeds per cell")
    for c in ("maneuver", "condition", "success", "crashed", "aborted", "not flown",
              "RMS pos median / p90 (m)"):
        t.add_column(c)
    for r in summary["rows"]:
        med, p90 = r["rms_pos_median_m"], r["rms_pos_p90_m"]
        pos = "–" if med is None else f"{med:.2f} / {p90:.2f}"
        ok = r["success_rate"]
        col = "green" if ok == 1 else ("yellow" if ok >= 0.8 else "red")
        t.add_row(r["maneuver"], r["condition"], f"[{col}]{100 * ok:.0f} %[/{col}]",
                  str(r["crashed"]), str(r["aborted"] + r["error"]), str(r["not_flown"]), pos)
    return t


def _cmd_campaign(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from aerobat.campaign.conditions import load_conditions
    from aerobat.campaign.run import run_campaign
    from aerobat.io_utils import check_output_folder
    from aerobat.sim.showcase import make_console

    conds = load_conditions(args.conditions)  # before anything runs: bad input fails fast
    check_output_folder(args.out, "--out")
    if args.only:
        missing = sorted(set(args.only) - {c.name for c in conds})
        if missing:
            raise ValueError(f"--only: condition(s) {missing} not in {args.conditions}")
        conds = tuple(c for c in conds if c.name in args.only)
    con = make_console()
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeRemainingColumn(), console=con,
                  transient=False) as prog:
        task = prog.add_task("preparing", total=None)

        def say(msg: str) -> None:
            prog.update(task, description=msg[:60])
            con.log(msg)

        def on_cell(res: dict, k: int, n: int) -> None:
            prog.update(task, total=n, completed=k,
                        description=f"{res['maneuver']} / {res['condition']}")
            if res["status"] != "completed":
                con.log(f"{res['cell']}: {res['status']}: {res.get('cause', '')}")

        s = run_campaign(args.maneuvers, conds, args.seeds, args.out,
                         first_seed=args.first_seed, executor=args.executor,
                         workers=args.workers, address=args.address, resume=args.resume,
                         quick=args.quick, demo_seed=args.demo_seed,
                         controller_model=args.controller_model, progress=say,
                         on_cell=on_cell)
    con.print(_table(s))
    con.print(f"report: {Path(args.out) / 'report.md'}  summary: "
              f"{Path(args.out) / 'summary.json'}  ({s['seconds_this_run']:.0f} s)")
    return 0


def add_commands(subparsers) -> None:
    """Register ``campaign`` on the ``aerobat`` subparsers."""
    p = subparsers.add_parser("campaign", help="robustness campaign: maneuvers x conditions "
                              "x seeds", description=__doc__.split("\n\n")[0])
    p.add_argument("--maneuvers", nargs="+", required=True, help="library maneuvers")
    p.add_argument("--seeds", type=int, default=20, help="world seeds per cell (default 20)")
    p.add_argument("--first-seed", type=int, default=0,
                   help="the first world seed (default 0): seeds FIRST .. FIRST+SEEDS-1")
    p.add_argument("--conditions", required=True,
                   help="conditions file (JSON) or a shipped name: robustness")
    p.add_argument("--only", nargs="+", metavar="NAME",
                   help="fly only these conditions of the file")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local processes (default) or Ray")
    p.add_argument("--address", default=None,
                   help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel flights (default: the CPUs available)")
    p.add_argument("--resume", action="store_true",
                   help="continue a stopped campaign in --out (flies only missing cells)")
    p.add_argument("--quick", action="store_true",
                   help="prepare with 2 demonstrations and 1 tuning trial")
    p.add_argument("--demo-seed", type=int, default=0, help="demonstrations' seed")
    p.add_argument("--controller-model", choices=CONTROLLER_MODELS,
                   default=DEFAULT_CONTROLLER_MODEL, help="what the controller plans with")
    p.set_defaults(func=_cmd_campaign)
