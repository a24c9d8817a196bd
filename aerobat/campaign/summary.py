"""A campaign's results per cell of the table (maneuver × condition), and its report.

Per (maneuver, condition): ``n`` flights, ``success`` (completed and flown) and its rate,
``crashed`` / ``aborted`` / ``error`` / ``not_flown`` counts, the RMS position error to
the intent over the *completed* flights (median, 90th percentile, max, m), the median RMS
attitude error (rad), the median mean |collective|, and the causes of the failures
(one line each, with their count).
"""

from __future__ import annotations

import math
import re
from collections import Counter

import numpy as np

__all__ = ["summarize", "markdown_table", "SUMMARY_FORMAT"]

SUMMARY_FORMAT = "aerobat.campaign_summary/1"


def _q(v: list, q: float) -> float | None:
    v = [x for x in v if x is not None and math.isfinite(x)]
    return float(np.percentile(v, q)) if v else None


def _cause(r: dict) -> str:
    """The failure's cause without its numbers (times, distances), so that like causes
    group: "diverged: estimated position # m from the target (> # m)"."""
    c = r.get("cause") or r.get("status", "")
    c = c.split(" at t=")[0]
    return re.sub(r"-?\d+(\.\d+)?", "#", c)[:80]


def summarize(results: list[dict], maneuvers, conditions) -> list[dict]:
    """Rows in the campaign's order (module docstring); ``conditions`` are names."""
    rows = []
    for m in maneuvers:
        for c in conditions:
            rs = [r for r in results if r["maneuver"] == m and r["condition"] == c]
            if not rs:
                continue
            comp = [r for r in rs if r["status"] == "completed"]
            st = Counter(r["status"] for r in rs)
            pos = [r.get("rms_pos_m") for r in comp]
            rows.append({
                "maneuver": m, "condition": c, "n": len(rs),
                "success": sum(bool(r["success"]) for r in rs),
                "success_rate": sum(bool(r["success"]) for r in rs) / len(rs),
                "crashed": st.get("crashed", 0), "aborted": st.get("aborted", 0),
                "error": st.get("error", 0),
                "not_flown": sum(1 for r in comp if r.get("not_flown")),
                "rms_pos_median_m": _q(pos, 50), "rms_pos_p90_m": _q(pos, 90),
                "rms_pos_max_m": _q(pos, 100),
                "rms_att_median_rad": _q([r.get("rms_att_rad") for r in comp], 50),
                "collective_median": _q([r.get("mean_abs_collective") for r in comp], 50),
                "fallbacks": sum(int(r.get("n_fallbacks") or 0) for r in rs),
                "failure_causes": dict(Counter(_cause(r) for r in rs
                                               if r["status"] != "completed")),
            })
    return rows


def _f(v, nd=2) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def markdown_table(rows: list[dict]) -> str:
    """The summary as a Markdown table (one row per maneuver × condition)."""
    lines = ["| maneuver | condition | flights | success | crashed | aborted | not flown | "
             "RMS pos median / p90 / max (m) | RMS att to the intent, median (rad) | failures |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        causes = "; ".join(f"{k} ×{v}" for k, v in r["failure_causes"].items()) or "–"
        err = f" (+{r['error']} errors)" if r["error"] else ""
        lines.append(
            f"| {r['maneuver']} | {r['condition']} | {r['n']} | "
            f"{100 * r['success_rate']:.0f} % | {r['crashed']} | {r['aborted']}{err} | "
            f"{r['not_flown']} | {_f(r['rms_pos_median_m'])} / {_f(r['rms_pos_p90_m'])} / "
            f"{_f(r['rms_pos_max_m'])} | {_f(r['rms_att_median_rad'])} | {causes} |")
    return "\n".join(lines)
