"""World showcase behind ``aerobat sim hover``, ``aerobat sim trim`` and, for now, ``aerobat demo``.

World-side code: it may use the simulator's equations (the hover-hold LQR is
designed on the world's own linearisation). The learning side never imports it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from aerobat.geometry import euler_batch
from aerobat.io_utils import atomic_write, atomic_write_json
from aerobat.logs import FlightLog
from aerobat.plant import ExitStatus
from aerobat.sim.hover_hold import HoverHold
from aerobat.sim.wind import WindConfig
from aerobat.sim.world import World, WorldConfig

HOVER_ALTITUDE_M = 10.0
CONTROL_HZ = 20.0
HELD_RADIUS_M = 2.0  # a hover "held" if it never strays further than this


def make_console() -> Console:
    """A rich console; 110 columns when not writing to a terminal (logs, CI, pipes)."""
    return Console() if sys.stdout.isatty() else Console(width=110)


@dataclass(frozen=True)
class HoverResult:
    """A hover-hold flight: its log and how well it held (true state, m and deg)."""

    log: FlightLog
    target: np.ndarray  # (13,) the hover target
    status: ExitStatus
    rms_position_m: float
    max_position_m: float
    rms_attitude_deg: float
    rms_collective: float
    held: bool


def fly_hover(seconds: float = 10.0, wind=(0.0, 0.0, 0.0), turbulence: float = 0.0,
              seed: int = 0, estimate_noise: bool = True) -> HoverResult:
    """Trim the world for hover 10 m up and hold it for ``seconds`` with an LQR at 20 Hz."""
    cfg = WorldConfig(wind=WindConfig(steady_mps=tuple(wind), turbulence=turbulence),
                      max_duration_s=seconds + 1.0,
                      **({} if estimate_noise else {"estimator": "perfect"}))
    world = World(cfg, seed=seed)
    target = world.hover_trim.x_full[:13].copy()
    target[2] = -HOVER_ALTITUDE_M
    ctrl = HoverHold.design(world.config.airframe, target)
    world.reset(target, seed=seed)
    n = int(round(seconds * CONTROL_HZ))
    for _ in range(n):
        if not world.step(ctrl(world.state_estimate()), 1.0 / CONTROL_HZ).ok:
            break
    log = world.to_log(maneuver="hover", source="sim")
    x_true = log.extras["x_true"]
    dpos = np.linalg.norm(x_true[:, :3] - target[:3], axis=1)
    eul = np.degrees(euler_batch(np.ascontiguousarray(x_true[:, 3:7])))
    datt = eul[:, :2] - np.degrees(world.hover_trim.euler[:2])
    return HoverResult(
        log=log, target=target, status=world.status,
        rms_position_m=float(np.sqrt(np.mean(dpos**2))),
        max_position_m=float(dpos.max()),
        rms_attitude_deg=float(np.sqrt(np.mean(np.sum(datt**2, axis=1)))),
        rms_collective=float(np.sqrt(np.mean(log.u[:, 3] ** 2))),
        held=world.status == ExitStatus.OK and float(dpos.max()) <= HELD_RADIUS_M,
    )


def hover_summary(r: HoverResult) -> dict:
    """JSON-ready summary of a hover flight."""
    return {
        "status": r.status.name, "held": r.held, "seconds": float(r.log.t[-1]),
        "rms_position_m": r.rms_position_m, "max_position_m": r.max_position_m,
        "rms_attitude_deg": r.rms_attitude_deg, "rms_collective": r.rms_collective,
    }


def print_hover_report(r: HoverResult, console: Console | None = None) -> None:
    console = console or make_console()
    table = Table(title="hover hold (true state vs target)")
    for col in ("status", "held", "time [s]", "RMS pos [m]", "max pos [m]",
                "RMS roll/pitch°"):
        table.add_column(col, no_wrap=True)
    table.add_row(r.status.name, "yes" if r.held else "NO", f"{r.log.t[-1]:.2f}",
                  f"{r.rms_position_m:.3f}", f"{r.max_position_m:.3f}",
                  f"{r.rms_attitude_deg:.2f}")
    console.print(table)


def save_hover_plot(r: HoverResult, path) -> None:
    from aerobat.viz.flight import plot_flight

    log = r.log
    fig = plot_flight(log.t, log.x, log.u, x_true=log.extras["x_true"], origin=r.target[:3],
                      title=f"hover hold: RMS position {r.rms_position_m:.2f} m "
                      f"({r.status.name})")
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))
    import matplotlib.pyplot as plt

    plt.close(fig)


def trim_rows(speeds=(5.0, 10.0, 14.5)) -> list[dict]:
    """Trim table rows: hover, inverted hover and forward flight at ``speeds`` m/s."""
    from aerobat.sim.trim import trim_forward, trim_hover

    rows = []
    cases = [("hover", trim_hover()), ("inverted", trim_hover(inverted=True))]
    from aerobat.sim.trim import TrimError

    for v in speeds:
        try:
            cases.append((f"fwd {v:g} m/s", trim_forward(v)))
        except TrimError as exc:  # one line naming the speed asked for
            raise ValueError(f"--speeds: no forward-flight trim at {v:g} m/s "
                             f"({str(exc).split(': ')[-1]})") from None
    for name, tr in cases:
        d = tr.diagnostics
        rows.append({
            "case": name,
            "roll_deg": float(np.degrees(tr.euler[0])),
            "pitch_deg": float(np.degrees(tr.euler[1])),
            "u": [float(v) for v in tr.u],
            "thrust_N": float(d.main_thrust),
            "torque_Nm": float(d.main_torque),
            "power_W": float(d.main_power + d.tail_power),
            "residual": float(tr.residual),
        })
    return rows


def print_trim_table(speeds=(5.0, 10.0, 14.5), console: Console | None = None) -> list[dict]:
    console = console or make_console()
    rows = trim_rows(speeds)
    table = Table(title="trim of the world model (X-Cell .60 published: hover torque "
                  "≈ 6.3 N·m; pitch ≈ −10° at 14.5 m/s)")
    for col in ("case", "roll°", "pitch°", "sticks u1 u2 u3 u4", "T [N]", "Q [N·m]", "P [W]"):
        table.add_column(col, justify="right", no_wrap=True)
    for r in rows:
        table.add_row(r["case"], f"{r['roll_deg']:.1f}", f"{r['pitch_deg']:.1f}",
                      " ".join(f"{v:+.2f}" for v in r["u"]), f"{r['thrust_N']:.1f}",
                      f"{r['torque_Nm']:.2f}", f"{r['power_W']:.0f}")
    console.print(table)
    return rows


def print_log_info(path, log: FlightLog, console: Console | None = None) -> None:
    console = console or make_console()
    table = Table(title=str(path))
    table.add_column("field")
    table.add_column("value")
    table.add_row("samples", f"{log.t.shape[0]} at {log.rate_hz:g} Hz")
    table.add_row("duration [s]", f"{log.t[-1] - log.t[0]:.3f}")
    table.add_row("source / maneuver", f"{log.source} / {log.maneuver or '-'}")
    table.add_row("seed", str(log.seed))
    table.add_row("extras", ", ".join(f"{k} {v.shape}" for k, v in log.extras.items()) or "-")
    if "status" in log.info:
        table.add_row("status", str(log.info["status"]))
    console.print(table)


def run_demo(out_dir: Path, seed: int = 0, seconds: float = 10.0) -> int:
    """The world showcase: trim table, hover in calm air and in turbulence, figure, report."""
    console = make_console()
    console.rule("aerobat demo: the world")
    rows = print_trim_table(console=console)
    results = {}
    for name, kw in (("calm", {}), ("turbulent", {"wind": (3.0, 1.0, 0.0), "turbulence": 1.5})):
        console.print(f"hover hold, {name} air, {seconds:g} s …")
        r = fly_hover(seconds=seconds, seed=seed, **kw)
        print_hover_report(r, console)
        results[name] = hover_summary(r)
        out_dir.mkdir(parents=True, exist_ok=True)
        save_hover_plot(r, out_dir / f"hover_{name}.png")
    summary = {"format": "aerobat.demo/1", "trim": rows, "hover": results}
    atomic_write_json(out_dir / "summary.json", summary)
    console.print(f"figures and summary.json written to {out_dir}/")
    return 0 if all(r["held"] for r in results.values()) else 1
