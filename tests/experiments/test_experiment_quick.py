"""``aerobat experiment ... --quick``: metrics.json keys and sanity, report and figures.

The learned arm is fed the pilot's intended trajectory (resampled to 20 Hz) as a known
feasible target -- in tests only, to exercise its code path without trajectory learning.
"""

import json

import numpy as np
import pytest

from aerobat.experiments.cli import run_experiment
from aerobat.experiments.targets import intended_target

KEYS = ("rms_pos_autonomous_m", "rms_pos_demos_m", "rms_pos_handcoded_m", "handcoded_crashed",
        "mean_abs_collective_autonomous", "mean_abs_collective_handcoded", "crashed",
        "rms_hover_dev_autonomous_m", "rms_hover_dev_handcoded_m", "rms_hover_dev_demos_m")


def intended_provider(model):
    from aerobat.pilot.demonstrate import intended_for

    def prov(demos, _model, name):
        return intended_target(intended_for(name), name=name), model

    return prov


@pytest.mark.parametrize("name,maneuvers", [("flips-rolls", ("flips", "rolls")),
                                            ("tic-toc", ("tictoc",))])
def test_quick_experiment_writes_sane_metrics(tmp_path, model, name, maneuvers):
    m = run_experiment(name, tmp_path, quick=True, seed=0, model=model,
                       target_provider=intended_provider(model))
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk == m and m["format"] == "aerobat.experiment/1" and m["quick"] is True
    assert set(m["maneuvers"]) == set(maneuvers)
    for man, mm in m["maneuvers"].items():
        for k in KEYS:
            assert k in mm, (man, k)
        assert len(mm["rms_pos_demos_m"]) == 2
        assert all(0 < v < 50 for v in mm["rms_pos_demos_m"])
        for k in ("rms_pos_autonomous_m", "rms_pos_handcoded_m"):
            assert mm[k] is not None and 0 <= mm[k] < 50
        for k in ("mean_abs_collective_autonomous", "mean_abs_collective_handcoded"):
            assert 0 < mm[k] <= 1
        assert isinstance(mm["crashed"], bool) and isinstance(mm["handcoded_crashed"], bool)
        assert (tmp_path / f"{man}.png").stat().st_size > 1000
        # the known-feasible target flies (with the tests' hand-calibrated crude model):
        # no failure, within a few metres of the intent
        assert mm["crashed"] is False and mm["rms_pos_autonomous_m"] < 10.0
        assert np.isfinite(mm["rms_att_autonomous_rad"])
    rep = (tmp_path / "report.md").read_text()
    assert "RMS position error to the intent" in rep and f"{maneuvers[0]}.png" in rep


def test_learned_arm_without_trajectory_learning_fails_clearly(tmp_path, model, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_traj(name, *a, **k):
        if name.startswith("aerobat.trajectory"):
            raise ImportError("No module named 'aerobat.trajectory'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_traj)
    monkeypatch.setattr("importlib.import_module",
                        lambda n, *a: no_traj(n) if n.startswith("aerobat.trajectory")
                        else real(n, fromlist=["_"]))
    from aerobat.experiments.targets import TrajectoryLearningUnavailable

    with pytest.raises(TrajectoryLearningUnavailable, match="trajectory learning"):
        run_experiment("tic-toc", tmp_path, quick=True, model=model)
    assert not (tmp_path / "metrics.json").exists()


def test_quick_model_improvement_refits_and_reflies(tmp_path, model):
    from aerobat.model.fit import BodyAccelModel
    from aerobat.pilot.demonstrate import demonstrations

    corpus = demonstrations("flips", 2, seed=7)  # a small "corpus" (flip demonstrations)
    seen = []

    def prov(demos, m, name):
        seen.append(m)
        return intended_provider(model)(demos, m, name)

    m = run_experiment("model-improvement", tmp_path, quick=True, maneuver="flips",
                       improve_mode="refit",
                       model=BodyAccelModel.from_crude_params(model), corpus=corpus,
                       target_provider=prov)
    mm = m["maneuvers"]["flips"]
    assert len(mm["rms_pos_by_round_m"]) == 2 and all(0 < v < 10 for v in
                                                       mm["rms_pos_by_round_m"])
    assert mm["rms_pos_by_round_m"][0] == mm["rms_pos_autonomous_m"]
    # round 1 was planned with a refitted model (not the hand-calibrated one)
    assert len(seen) == 2 and seen[1] is not seen[0]
    assert not np.allclose(seen[1].theta, seen[0].theta)
    assert (tmp_path / "rounds.png").exists()


def test_bias_residuals_recover_a_known_bias(model):
    """A 'flight' of the crude model itself with a hidden bias β(t): the residuals of the
    bias-free model are exactly β (closed form of the semi-implicit step)."""
    from types import SimpleNamespace

    from aerobat.experiments.autonomous import Target
    from aerobat.experiments.improve import bias_residuals
    from aerobat.logs import FlightLog
    from aerobat.model.crude_dynamics import crude_rollout

    rng = np.random.default_rng(0)
    N, dt = 40, 0.05
    x0 = np.zeros(13)
    x0[3] = 1.0
    x0[2] = -25.0
    u = model.hover_controls() + 0.05 * rng.standard_normal((N, 4))
    beta = 0.5 * rng.standard_normal((N, 6))
    xs = crude_rollout(x0, u, model, dt, beta)
    log = FlightLog(t=np.arange(N + 1) * dt, x=xs, u=np.vstack([u, u[-1:]]), rate_hz=20.0,
                    source="test")
    target = Target(xs, u, dt)
    r, flown = bias_residuals(SimpleNamespace(log=log, u=u), target, model)
    assert flown.all()
    assert np.allclose(r, beta, atol=1e-9)
    # with the true bias in the target's model nothing is left
    r2, _ = bias_residuals(SimpleNamespace(log=log, u=u),
                           Target(xs, u, dt, np.vstack([beta, beta[-1:]])), model)
    assert np.allclose(r2, 0.0, atol=1e-9)
