"""Robustness campaigns (issue 9): the learned controller flown over a grid of maneuvers ×
conditions (wind, turbulence, gusts, estimate noise and latency, airframe changes,
faults) × seeds, on local processes or Ray, with results written cell by cell so that a
stopped campaign resumes where it was. World side and learning side meet here, as in
:mod:`aerobat.experiments`. See docs/reliability.md.
"""

from aerobat.campaign.cells import Cell, cell_id, grid, metrics_only, run_cell
from aerobat.campaign.conditions import Condition, conditions_from_dict, load_conditions
from aerobat.campaign.run import run_campaign
from aerobat.campaign.spec import FlightSpec, load_spec, prepare_spec, save_spec

__all__ = ["Cell", "Condition", "FlightSpec", "cell_id", "conditions_from_dict", "grid",
           "load_conditions", "load_spec", "metrics_only", "prepare_spec", "run_campaign",
           "run_cell", "save_spec"]
