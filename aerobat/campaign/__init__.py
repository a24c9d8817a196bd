"""Robustness campaigns (issue 9): the learned controller flown over a grid of maneuvers ×
conditions (wind, turbulence, gusts, estimate noise and latency, airframe changes,
faults) × seeds, on local processes or Ray, with results written cell by cell so that a
stopped campaign resumes where it was. World side and learning side meet here, as in
:mod:`aerobat.experiments`. See docs/reliability.md.

The main names are re-exported lazily: importing the package (the CLI does, to build
its parser) does not load the world or the controller.
"""

from __future__ import annotations

from aerobat._lazy import lazy_getattr

_EXPORTS = {
    **{n: ("aerobat.campaign.cells", n) for n in ("Cell", "cell_id", "grid", "metrics_only",
                                                  "run_cell")},
    **{n: ("aerobat.campaign.conditions", n) for n in ("Condition", "conditions_from_dict",
                                                       "load_conditions")},
    "run_campaign": ("aerobat.campaign.run", "run_campaign"),
    **{n: ("aerobat.campaign.spec", n) for n in ("FlightSpec", "load_spec", "prepare_spec",
                                                 "save_spec")},
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_getattr(__name__, _EXPORTS)
