"""``aerobat learn-trajectory`` end to end on tiny inputs, and bad input (exit 2, one line
naming the file and field, nothing written)."""

import dataclasses
import sys

import numpy as np
import pytest

from aerobat.cli import main
from aerobat.logs import FlightLog, save
from aerobat.logs import load as load_log
from aerobat.model.crude_dynamics import CrudeModelParams
from aerobat.model.fit import BodyAccelModel
from aerobat.model.io import save_model
from aerobat.trajectory.learned import load

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from test_em import _demos  # noqa: E402  (synthetic warped demonstrations)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    p, x, u, taus, demos = _demos(0, M=3)
    paths = []
    for k, dm in enumerate(demos):
        log = FlightLog(t=dm.t.copy(), x=dm.x.copy(), u=np.clip(dm.u, -1, 1), rate_hz=25.0,
                        source="test", maneuver="hover", seed=k)
        paths.append(str(save(log, d / f"demo_{k}.npz")))
    model = str(save_model(BodyAccelModel.from_crude_params(CrudeModelParams()),
                           d / "model.json"))
    return d, paths, model


def test_learn_trajectory_end_to_end(inputs, capsys):
    d, paths, model = inputs
    out = d / "traj.npz"
    rc = main(["learn-trajectory", *paths, "--model", model, "--out", str(out), "--rate", "25",
               "--prior", "heading", "--max-iter", "15", "--quiet"])
    assert rc == 0
    lt = load(out)
    assert lt.n_demos == 3 and lt.names == paths
    assert lt.priors and lt.priors[0]["prior"] == "fixed heading"
    assert lt.options["rate_hz"] == 25.0
    text = capsys.readouterr().out
    assert "learned trajectory written to" in text and "demo_0.npz" in text


def test_learn_trajectory_with_a_shared_drift(inputs):
    d, paths, model = inputs
    out = d / "traj_shared.npz"
    rc = main(["learn-trajectory", *paths, "--model", model, "--out", str(out), "--rate", "25",
               "--max-iter", "15", "--shared-drift", "--quiet"])
    assert rc == 0
    lt = load(out)
    assert lt.options["shared_drift"] is True and lt.drift.shape == (3, lt.t.size, 3)
    assert np.all(np.isfinite(lt.x))


def _bad_log(path):
    good = np.load(path, allow_pickle=False)
    d = {k: good[k] for k in good.files}
    d["x"] = d["x"][:, :12]
    bad = path.replace("demo_1", "bad_demo")
    np.savez(bad, **d)
    return bad


@pytest.mark.parametrize("case", ["bad_field", "one_demo", "missing_model", "bad_rate",
                                  "two_maneuvers"])
def test_bad_input_exit_2_one_line_nothing_written(inputs, capsys, case):
    d, paths, model = inputs
    out = d / f"never_{case}.npz"
    args = ["learn-trajectory", *paths, "--model", model, "--out", str(out), "--rate", "25",
            "--quiet"]
    want = []
    if case == "bad_field":
        bad = _bad_log(paths[1])
        args[2] = bad
        want = [bad, "'x'"]
    elif case == "one_demo":
        args = ["learn-trajectory", paths[0], "--model", model, "--out", str(out), "--quiet"]
        want = ["DEMOS", "at least 2"]
    elif case == "missing_model":
        args[args.index(model)] = str(d / "nope.json")
        want = ["nope.json"]
    elif case == "bad_rate":
        args[args.index("25")] = "50"
        want = [paths[0], "'rate_hz'"]
    else:   # the logs name two different maneuvers
        other = str(d / "other_maneuver.npz")
        save(dataclasses.replace(load_log(paths[1]), maneuver="flips"), other)
        args[3] = other
        args += ["--prior", "maneuver"]
        want = ["--prior maneuver", "2 maneuvers"]
    capsys.readouterr()
    rc = main(args)
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1, err
    for w in want:
        assert w in err, err
    assert not out.exists()
    assert not any(p.name.startswith(".never") for p in d.iterdir())


def test_progress_bar_path(inputs, capsys):
    d, paths, model = inputs
    out = d / "traj_progress.npz"
    rc = main(["learn-trajectory", *paths[:2], "--model", model, "--out", str(out), "--rate",
               "25", "--max-iter", "4"])
    assert rc == 0 and out.exists()
    lt = load(out)
    assert "EM" in capsys.readouterr().out
    assert lt.iterations <= 4 and lt.loglik.size >= lt.iterations
