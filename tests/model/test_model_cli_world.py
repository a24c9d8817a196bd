"""learn-model and evaluate-model; the learned model against the baseline on the world."""

import argparse
import hashlib
from pathlib import Path

import numpy as np
import pytest
import sysid_flights as F
from synthetic import synthetic_log

from aerobat.logs import save
from aerobat.model.baseline import fit_baseline
from aerobat.model.cli import add_commands
from aerobat.model.evaluate import evaluate
from aerobat.model.fit import FitOptions, fit_model
from aerobat.model.io import load_model


def _run(argv):
    p = argparse.ArgumentParser(prog="aerobat")
    add_commands(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(argv)
    return args.func(args)


def test_learn_and_evaluate_model_commands(tmp_path, capsys):
    files = []
    for s in range(2):
        f = tmp_path / f"flight{s}.npz"
        save(synthetic_log(20 + s, duration=20.0), f)
        files.append(str(f))
    out = tmp_path / "model.json"
    assert _run(["learn-model", *files, "--out", str(out), "--criterion", "lagged"]) == 0
    text = capsys.readouterr().out
    assert "C_4" in text and "held-out simulated errors" in text and "baseline" in text
    m = load_model(out)
    assert m.fit_info["options"]["criterion"] == "lagged"
    data = m.fit_info["data"]
    assert len(data) == 2
    assert all(d["file"].endswith(f"flight{i}.npz") for i, d in enumerate(data))
    # the recorded digests are the files' own (hashlib on the bytes, not the CLI's helper)
    assert [d["sha256"] for d in data] == [hashlib.sha256(Path(f).read_bytes()).hexdigest()
                                           for f in files]
    png = tmp_path / "pred.png"
    assert _run(["evaluate-model", str(out), files[0], "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "1s" in text and "acceleration RMS" in text and png.stat().st_size > 1000


def test_learn_model_names_a_bad_file(tmp_path):
    good = tmp_path / "good.npz"
    save(synthetic_log(30, duration=5.0), good)
    lg = synthetic_log(31, duration=5.0)
    bad = tmp_path / "gappy.npz"
    from aerobat.logs import FlightLog

    keep = np.ones(lg.n_samples, bool)
    keep[200:210] = False
    save(FlightLog(t=lg.t[keep], x=lg.x[keep], u=lg.u[keep], rate_hz=100.0, source="s"), bad)
    with pytest.raises(ValueError, match=r"gappy\.npz: gap in time"):
        _run(["learn-model", str(good), str(bad), "--out", str(tmp_path / "m.json")])
    assert not (tmp_path / "m.json").exists()


def test_learned_model_beats_baseline_on_held_out_aerobatic_world_flight():
    # ~6 min of flight: hover sweeps, forward flight, open-loop roll/flip attempts
    train = F.corpus(seeds_hover=range(3), seeds_forward=range(1), seeds_aero=range(8),
                     hover_s=30.0, forward_s=40.0, aero_s=25.0)
    held = F.corpus(seeds_aero=range(500, 504), aero_s=25.0)
    logs = [lg for _, lg in train]
    res = fit_model(logs, FitOptions(criterion="lagged", lagged_max_iter=4),
                    names=[n for n, _ in train])
    base = fit_baseline(logs)
    hl = [lg for _, lg in held]
    r_m = evaluate(res.model, hl, horizons=(1.0,))
    r_b = evaluate(base, hl, horizons=(1.0,))
    assert r_m.rms["1s"]["position_m"] < r_b.rms["1s"]["position_m"]
    assert r_m.rms["1s"]["attitude_rad"] < r_b.rms["1s"]["attitude_rad"]


def test_evaluate_model_refuses_horizons_no_log_can_hold(tmp_path):
    """A horizon longer than every log gives no window: refused, not a table of NaN."""
    f = tmp_path / "flight.npz"
    save(synthetic_log(20, duration=5.0), f)
    out = tmp_path / "model.json"
    assert _run(["learn-model", str(f), "--out", str(out)]) == 0
    with pytest.raises(ValueError, match="--horizons: no window of 100 s"):
        _run(["evaluate-model", str(out), str(f), "--horizons", "1", "100"])
