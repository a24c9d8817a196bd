"""The maneuver's priors are placed in the learner's hidden time (the pilot's tempo)."""

from types import SimpleNamespace

import numpy as np
import pytest

import aerobat.maneuvers as M
from aerobat.experiments.targets import _priors_for
from aerobat.trajectory.model import priors_from_kinds


def _demo(duration, start=(1.0, 2.0, -20.0)):
    x = np.zeros((5, 13))
    x[:, 0:3] = start
    x[:, 3] = 1.0
    return SimpleNamespace(x=x, duration=duration, t=np.linspace(0.0, duration, 5))


def test_experiment_priors_span_the_demonstrations_mean_duration():
    D = M.get("flips").duration
    demos = [_demo(1.10 * D), _demo(1.16 * D)]
    pri = _priors_for("flips", demos)
    assert max(a.t_end for a in pri) == pytest.approx(1.13 * D)
    spin = next(a for a in pri if a.label == "flips")
    sk = next(a for a in M.get("flips").sketch(20.0).annotations if a.label == "flips")
    assert (spin.t_start, spin.t_end) == pytest.approx((1.13 * sk.t_start, 1.13 * sk.t_end))
    assert np.allclose(spin.prior.center, (1.0, 2.0, -20.0))


def test_cli_maneuver_prior_spans_the_given_duration():
    demos = [_demo(9.0)]
    pri = priors_from_kinds(["maneuver"], demos, 9.0, maneuver="rolls")
    assert max(a.t_end for a in pri) == pytest.approx(9.0)
    assert min(a.t_start for a in pri) == 0.0
