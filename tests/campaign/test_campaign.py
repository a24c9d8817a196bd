"""Campaigns: specs on disk, deterministic cells, executors agree, kill -9 and resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from aerobat.campaign import grid, load_spec, metrics_only, run_campaign, run_cell, save_spec
from aerobat.campaign.store import Store
from aerobat.campaign.summary import summarize
from aerobat.cli import main

HERE = Path(__file__).parent


def test_spec_round_trip_and_corruption(spec, tmp_path):
    p = save_spec(spec, tmp_path / "hover.npz")
    s = load_spec(p)
    np.testing.assert_array_equal(s.target.x, spec.target.x)
    np.testing.assert_array_equal(s.reference, spec.reference)
    assert s.model == spec.model and s.digest() == spec.digest()
    np.testing.assert_array_equal(s.weights.state, spec.weights.state)
    p.write_bytes(p.read_bytes()[:200])
    with pytest.raises(ValueError, match="hover.npz: not a readable NPZ"):
        load_spec(p)


def test_spec_keeps_its_rate_reference_and_older_files_read_as_zero(spec, tmp_path):
    import dataclasses
    import json

    assert spec.rate_reference == "zero"  # the fixture is built without it
    t = dataclasses.replace(spec, rate_reference="target")
    s = load_spec(save_spec(t, tmp_path / "t.npz"))
    assert s.rate_reference == "target" and s.digest() == t.digest() != spec.digest()
    # a file written before the field existed (no meta key) keeps its digest and is "zero"
    s0 = load_spec(save_spec(spec, tmp_path / "z.npz"))
    with np.load(tmp_path / "z.npz") as z:
        assert "rate_reference" not in json.loads(str(z["meta"]))
    assert s0.rate_reference == "zero" and s0.digest() == spec.digest()
    with np.load(tmp_path / "t.npz") as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(str(data["meta"]))
    data["meta"] = np.array(json.dumps({**meta, "rate_reference": "velocity"}))
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(ValueError, match="bad.npz: meta.rate_reference"):
        load_spec(tmp_path / "bad.npz")


def test_spec_keeps_the_rotor_models_collective_scaling(spec, tmp_path):
    import dataclasses

    from aerobat.model.rotor_lag import N_LAG, RotorLagModel

    th = np.zeros((3, N_LAG))
    th[:, 1:4] = -3.0 * np.eye(3)
    lag = RotorLagModel(0.03, spec.target.dt, th, (0.9, 0.9, 0.9), (0.5, 0.25, 0.0))
    s = load_spec(save_spec(dataclasses.replace(spec, lag=lag), tmp_path / "lag.npz"))
    assert s.lag.kappa == lag.kappa and s.lag.r2 == lag.r2
    np.testing.assert_array_equal(s.lag.theta, th)


def test_same_cell_same_metrics_other_seed_other_flight(spec, small_conditions):
    c = small_conditions[1]
    a, b = run_cell(spec, c, 3), run_cell(spec, c, 3)
    assert metrics_only(a) == metrics_only(b)
    assert a["status"] == "completed" and a["success"]
    other = run_cell(spec, c, 4)
    assert other["rms_pos_m"] != a["rms_pos_m"] and other["wind_mps"] != a["wind_mps"]


def _cells(root) -> dict:
    return {r["cell"]: metrics_only(r) for r in Store(root).read_cells()}


@pytest.fixture(scope="module")
def sequential(spec, small_conditions, tmp_path_factory):
    out = tmp_path_factory.mktemp("seq")
    run_campaign(["hover"], small_conditions, 3, out, workers=1, specs={"hover": spec})
    return out


def test_campaign_writes_every_cell_summary_and_report(sequential, small_conditions):
    cells = _cells(sequential)
    assert set(cells) == {c.id for c in grid(["hover"], small_conditions, 3)}
    s = json.loads((sequential / "summary.json").read_text())
    assert s["flights"] == 6 and [r["n"] for r in s["rows"]] == [3, 3]
    assert (sequential / "figures" / "success.png").stat().st_size > 1000
    assert "| hover | wind 4 m/s | 3 |" in (sequential / "report.md").read_text()


def test_two_local_workers_give_the_same_results(sequential, spec, small_conditions, tmp_path):
    run_campaign(["hover"], small_conditions, 3, tmp_path, workers=2, specs={"hover": spec})
    assert _cells(tmp_path) == _cells(sequential)


def test_first_seed_flies_the_later_seeds_as_the_cells_of_a_longer_campaign(
        sequential, spec, small_conditions, tmp_path):
    """Seeds 1-2 as their own campaign (``first_seed=1``) equal cells 1-2 of seeds 0-2;
    resuming it with another first seed is refused."""
    run_campaign(["hover"], small_conditions, 2, tmp_path, first_seed=1, workers=1,
                 specs={"hover": spec})
    later = _cells(tmp_path)
    full = _cells(sequential)
    assert set(later) == {c.id for c in grid(["hover"], small_conditions, 2, 1)}
    assert len(later) == 4 and all(later[k] == full[k] for k in later)
    assert "seeds 1–2" in (tmp_path / "report.md").read_text()
    with pytest.raises(ValueError, match="field 'first_seed' differs"):
        run_campaign(["hover"], small_conditions, 2, tmp_path, first_seed=0, resume=True,
                     specs={"hover": spec})


def test_existing_campaign_needs_resume_and_the_same_grid(sequential, spec, small_conditions):
    with pytest.raises(ValueError, match="campaign.json: a campaign is already there"):
        run_campaign(["hover"], small_conditions, 3, sequential, specs={"hover": spec})
    with pytest.raises(ValueError, match="field 'seeds' differs"):
        run_campaign(["hover"], small_conditions, 4, sequential, resume=True,
                     specs={"hover": spec})


_DRIVER = """
import sys
sys.path.insert(0, {here!r})
from conftest import hover_spec, SMALL
from aerobat.campaign import conditions_from_dict, run_campaign
run_campaign(["hover"], conditions_from_dict(SMALL), 3, {out!r}, workers=1,
             specs={{"hover": hover_spec()}})
"""


def test_killed_campaign_resumes_without_recomputing_or_losing(sequential, spec,
                                                               small_conditions, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _DRIVER.format(here=str(HERE), out=str(out))],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    cells = out / "cells"
    deadline = time.monotonic() + 600  # a safety net for a hung child, not a timing claim
    while time.monotonic() < deadline and proc.poll() is None:
        if cells.is_dir() and len(list(cells.glob("*.json"))) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in cells.glob("*.json")}
    assert 2 <= len(before) < 6
    flown = []
    run_campaign(["hover"], small_conditions, 3, out, workers=1, resume=True,
                 specs={"hover": spec}, on_cell=lambda r, k, n: flown.append(r["cell"]))
    assert len(flown) == 6 - len(before) and not {f + ".json" for f in flown} & set(before)
    after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in cells.glob("*.json")}
    assert all(after[k] == v for k, v in before.items())  # finished cells untouched
    assert _cells(out) == _cells(sequential)


def test_ray_executor_gives_the_same_results(sequential, spec, small_conditions, tmp_path):
    pytest.importorskip("ray")
    run_campaign(["hover"], small_conditions, 3, tmp_path, executor="ray", workers=2,
                 specs={"hover": spec})
    assert _cells(tmp_path) == _cells(sequential)


def test_summary_counts_against_a_hand_count():
    rs = [{"maneuver": "m", "condition": "c", "status": s, "success": ok, "not_flown": nf,
           "rms_pos_m": p, "cause": cause}
          for s, ok, nf, p, cause in [("completed", True, False, 1.0, ""),
                                      ("completed", False, True, 3.0, ""),
                                      ("crashed", False, True, 9.0, "crash at t=1.00 s"),
                                      ("aborted", False, True, 9.0, "diverged: 15.1 m at t=2 s"),
                                      ("aborted", False, True, 9.0, "diverged: 15.3 m at t=5 s"),
                                      ("completed", True, False, 2.0, "")]]
    (row,) = summarize(rs, ["m"], ["c"])
    assert (row["n"], row["success"], row["crashed"], row["aborted"], row["not_flown"]) == (
        6, 2, 1, 2, 1)
    assert row["rms_pos_median_m"] == 2.0 and row["rms_pos_max_m"] == 3.0  # completed only
    assert row["failure_causes"] == {"crash": 1, "diverged: # m": 2}


def test_cli_bad_conditions_exit_2_one_line(tmp_path, capsys):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"format": "aerobat.conditions/1",
                             "conditions": [{"name": "a", "wind_mps": 99}]}))
    assert main(["campaign", "--maneuvers", "flips", "--conditions", str(p), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "c.json: conditions[0] ('a').wind_mps: 99 outside" in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_maneuver_names_cannot_leave_the_output_folder(spec, small_conditions, tmp_path):
    with pytest.raises(ValueError, match=r"--maneuvers: '\.\./x' is not a maneuver name"):
        run_campaign(["../x"], small_conditions, 1, tmp_path / "o", specs={"../x": spec})
    assert not (tmp_path / "o").exists()


def test_cli_quick_campaign_end_to_end(tmp_path, capsys):
    """The real path: demonstrations, trajectory learning and §5.2 weights (quick), two
    seeds in one condition, the report and the terminal table."""
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"format": "aerobat.conditions/1",
                             "conditions": [{"name": "calm", "wind_mps": 0, "turbulence": 0}]}))
    out = tmp_path / "campaign"
    assert main(["campaign", "--maneuvers", "hover", "--seeds", "2", "--conditions", str(p),
                 "--quick", "--workers", "1", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    (row,) = s["rows"]
    assert row["n"] == 2 and row["success"] == 2 and row["rms_pos_median_m"] < 1.0
    assert load_spec(out / "prepared" / "hover.npz").source.startswith("learned from 2")
    assert "report:" in capsys.readouterr().out
