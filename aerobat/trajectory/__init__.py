"""Trajectory learning from multiple demonstrations (paper §4; learning side).

Modules: :mod:`.model` (generative model, options, priors as observations), :mod:`.eks`
(compiled extended Kalman smoother), :mod:`.em` (EM + time-warping loop), :mod:`.learned`
(result container and NPZ file), :mod:`.align` (time warping), :mod:`.baselines`,
:mod:`.metrics`, :mod:`.cli`.  The main names are re-exported lazily (importing the
package stays cheap)::

    from aerobat.trajectory import learn_trajectory, LearnOptions, load_learned
"""

from __future__ import annotations

from aerobat._lazy import lazy_getattr

_EXPORTS = {
    "learn_trajectory": ("aerobat.trajectory.em", "learn_trajectory"),
    "LearnOptions": ("aerobat.trajectory.model", "LearnOptions"),
    "priors_from_kinds": ("aerobat.trajectory.model", "priors_from_kinds"),
    "LearnedTrajectory": ("aerobat.trajectory.learned", "LearnedTrajectory"),
    "TimeVaryingModel": ("aerobat.trajectory.learned", "TimeVaryingModel"),
    "load_learned": ("aerobat.trajectory.learned", "load"),
    "save_learned": ("aerobat.trajectory.learned", "save"),
}

__all__ = sorted([*_EXPORTS, "PRIOR_KINDS"])

PRIOR_KINDS = ("in-place", "plane", "heading", "altitude", "maneuver")
"""The prior-knowledge kinds ``learn-trajectory --prior`` takes
(:func:`aerobat.trajectory.model.priors_from_kinds`); here, not in :mod:`.model`, so
that the CLI's parser does not import the compiled modules."""


__getattr__ = lazy_getattr(__name__, _EXPORTS)
