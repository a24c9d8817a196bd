"""Maneuver library: intents, parameters, prior knowledge, sketches, hand-coded targets.

Shared by the world side (the synthetic pilot plans its intended trajectories
from the sketches) and the learning side (§4's priors come from here); it
never imports :mod:`aerobat.sim`.  See ``docs/maneuvers.md``.

Quick use::

    from aerobat import maneuvers
    m = maneuvers.get("flips")
    sk = m.sketch(rate_hz=100.0, start=((0, 0, -25), 0.0))
    sk.x, sk.weights, sk.u          # (T, 13), (T, 12), (T, 4)
    sk.annotations                  # windowed priors in world coordinates
    maneuvers.hand_coded_target("flips", 100.0)   # (T, 13), infeasible baseline
"""

from aerobat.maneuvers.core import (
    AEROBATIC,
    CRUISE,
    DEFAULT_START_POSITION,
    FUNNEL,
    HOVER,
    PATH,
    TRANSITION,
    Chain,
    CostArrays,
    Maneuver,
    Phase,
    Plan,
    Segment,
    SequenceParams,
    Sketch,
    StickGuess,
    Tolerance,
    nominal_sticks,
    sample_times,
    sequence,
    sequence_plan,
    sketch_plan,
)
from aerobat.maneuvers.hand_coded import HAND_CODED, hand_coded_target
from aerobat.maneuvers.library import AIRSHOW_ORDER, MANEUVERS, airshow_parts, get, list_lines
from aerobat.maneuvers.params import ManeuverParams, params_table
from aerobat.maneuvers.priors import (
    AltitudeBand,
    Annotation,
    BodyAxis,
    Circle,
    FixedHeading,
    InPlace,
    Inverted,
    Prior,
    Still,
    Upright,
    VerticalPlane,
    annotate,
    hidden_time,
)

__all__ = [
    "AEROBATIC", "AIRSHOW_ORDER", "AltitudeBand", "Annotation", "BodyAxis", "CRUISE", "Chain",
    "CostArrays",
    "Circle", "DEFAULT_START_POSITION", "FUNNEL", "FixedHeading", "HAND_CODED", "HOVER",
    "InPlace", "Inverted", "MANEUVERS", "Maneuver", "ManeuverParams", "PATH", "Phase", "Plan",
    "Prior", "Segment", "Sketch", "Still", "StickGuess", "TRANSITION", "Tolerance", "Upright",
    "VerticalPlane", "airshow_parts", "annotate", "get", "hand_coded_target", "hidden_time",
    "list_lines",
    "nominal_sticks", "params_table", "sample_times", "sequence",
    "sequence_plan", "SequenceParams", "sketch_plan",
]
