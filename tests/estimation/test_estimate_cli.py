"""``aerobat estimate LOG --out LOG2`` end to end on a World flight flown on the EKF."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerobat.cli import main
from aerobat.geometry import state_difference
from aerobat.logs import load, save
from aerobat.sim.hover_hold import HoverHold
from aerobat.sim.wind import WindConfig
from aerobat.sim.world import World, WorldConfig


@pytest.fixture(scope="module")
def world_log(tmp_path_factory):
    """A 3 s hover-hold flight in light turbulence, EKF started perturbed from P0."""
    hold = HoverHold.design()
    cfg = WorldConfig(wind=WindConfig(steady_mps=(2.0, -1.0, 0.0), turbulence=0.5),
                      max_duration_s=4.0, ekf_init="perturbed")
    w = World(cfg, seed=13)
    w.reset(hold.target, seed=13)
    for _ in range(60):
        assert w.step(hold(w.state_estimate()), 0.05).ok
    log = w.to_log(maneuver="hover")
    path = tmp_path_factory.mktemp("est") / "flight.npz"
    save(log, path)
    return log, path


def _errors(x_true, x):
    return np.array([state_difference(a, b) for a, b in zip(x_true, x, strict=True)])


def test_estimate_cli_reproduces_onboard_filter_and_beats_it_with_smoother(world_log,
                                                                           tmp_path, capsys):
    log, path = world_log
    out = tmp_path / "re.npz"
    assert main(["estimate", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "log written to" in text and "smoother" in text
    new = load(out)
    ex = new.extras
    # the same compiled filter on the same raw streams from the same start state (row 0 of
    # the onboard stream, the World's filter start) gives the World's onboard stream bit for
    # bit (tolerance 0): rows >= 1 and the covariances. Row 0 differs: the World records
    # the filter's start (prior) before any reading, the re-estimate the posterior after the
    # first IMU sample (its magnetometer update)
    np.testing.assert_array_equal(ex["x_filter"][1:], log.x[1:])
    np.testing.assert_array_equal(ex["P_filter_diag"][1:], log.extras["P_filter_diag"][1:])
    np.testing.assert_array_equal(ex["x_smoother"], log.extras["x_smoother"])
    np.testing.assert_array_equal(new.x, ex["x_smoother"])        # --x smoother (default)
    np.testing.assert_array_equal(ex["x_onboard"], log.x)         # as flown, kept
    assert new.info["x_stream"] == "smoother" and new.info["estimation"]["init"] == "log"
    for k in ("imu.t", "imu.gyro_radps", "vision.p_m", "x_true"):  # raw streams carried over
        np.testing.assert_array_equal(ex[k], log.extras[k])
    # against the truth (independent of the filter): errors mostly inside 3σ, the
    # smoother's RMS below the filter's for position, attitude and velocity
    late = new.t > 1.0
    xt = ex["x_true"]
    df, ds = _errors(xt, ex["x_filter"])[late], _errors(xt, ex["x_smoother"])[late]
    assert np.mean(np.abs(df[:, :9]) < 3 * np.sqrt(ex["P_filter_diag"][late, :9])) > 0.9
    assert np.mean(np.abs(ds[:, :9]) < 3 * np.sqrt(ex["P_smoother_diag"][late, :9])) > 0.9
    assert np.abs(df[:, 0:3]).max() < 0.15
    for sl in (slice(0, 3), slice(3, 6), slice(6, 9)):
        assert np.sqrt(np.mean(ds[:, sl] ** 2)) < np.sqrt(np.mean(df[:, sl] ** 2))


def test_estimate_cli_filter_stream_truth_start_and_reestimating_its_output(world_log,
                                                                            tmp_path):
    log, path = world_log
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    assert main(["estimate", str(path), "--out", str(a), "--x", "filter"]) == 0
    la = load(a)
    np.testing.assert_array_equal(la.x[1:], log.x[1:])
    assert la.info["x_stream"] == "filter"
    # the output again: the onboard stream kept as x_onboard is the start, same result
    assert main(["estimate", str(a), "--out", str(b), "--x", "filter"]) == 0
    np.testing.assert_array_equal(load(b).x, la.x)
    # from the true start the filter differs (the World's start was perturbed) but agrees
    # with the truth within its uncertainty after the start
    assert main(["estimate", str(path), "--out", str(b), "--init", "truth"]) == 0
    lt = load(b)
    assert not np.array_equal(lt.extras["x_filter"], la.x)
    d = _errors(log.extras["x_true"], lt.extras["x_filter"])
    assert np.abs(d[:, 0:3]).max() < 0.15


def _rewrite(src, dst, change):
    """Copy an NPZ key by key, applying ``change(dict)`` (bypasses FlightLog validation)."""
    with np.load(src, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    change(d)
    np.savez(dst, **d)


def _bad(tmp_path, name, change, world_log):
    _, path = world_log
    bad = tmp_path / name
    _rewrite(path, bad, change)
    return bad


@pytest.mark.parametrize("case, field", [
    ("nan_gyro", "imu.gyro_radps"),
    ("mag_shape", "imu.mag_unit"),
    ("no_vision_var", "vision.var_m2"),
    ("no_raw", "imu"),
    ("zero_var", "vision.var_m2"),
])
def test_estimate_cli_bad_input_exit_2_one_line_nothing_written(world_log, tmp_path, capsys,
                                                                case, field):
    def change(d):
        if case == "nan_gyro":
            g = d["extra.imu.gyro_radps"].copy()
            g[5, 1] = np.nan
            d["extra.imu.gyro_radps"] = g
        elif case == "mag_shape":
            d["extra.imu.mag_unit"] = np.ascontiguousarray(d["extra.imu.mag_unit"][:, :2])
        elif case == "no_vision_var":
            del d["extra.vision.var_m2"]
        elif case == "no_raw":
            for k in [k for k in d if k.startswith(("extra.imu.", "extra.vision."))]:
                del d[k]
        elif case == "zero_var":
            v = d["extra.vision.var_m2"].copy()
            v[3] = 0.0
            d["extra.vision.var_m2"] = v

    bad = _bad(tmp_path, f"{case}.npz", change, world_log)
    out = tmp_path / "out.npz"
    capsys.readouterr()
    assert main(["estimate", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(bad) in err and field in err, err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == [bad.name]  # no temporary left either


def test_estimate_cli_missing_file_or_folder_exit_2(world_log, tmp_path, capsys):
    _, path = world_log
    assert main(["estimate", str(tmp_path / "nope.npz"), "--out", str(tmp_path / "o.npz")]) == 2
    assert main(["estimate", str(path), "--out", str(tmp_path / "no_dir" / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert "no_dir" in err and not (tmp_path / "o.npz").exists()


def test_estimate_cli_log_without_truth_or_with_noise_estimator(tmp_path, capsys):
    w = World(WorldConfig(estimator="noise", max_duration_s=1.0), seed=1)
    w.step(w.hover_trim.u, 0.5)
    path = tmp_path / "noise.npz"
    save(w.to_log(), path)
    assert main(["estimate", str(path), "--out", str(tmp_path / "o.npz")]) == 2
    assert "no raw sensor streams" in capsys.readouterr().err


def test_reestimate_rejects_bad_ekf_info(world_log):
    from aerobat.estimation.cli import reestimate

    log, _ = world_log
    info = dict(log.info)
    info["ekf"] = {**info["ekf"], "bogus": 1.0}
    with pytest.raises(ValueError, match="unknown key"):
        reestimate(dataclasses.replace(log, info=info), name="f.npz")
    with pytest.raises(ValueError, match="--x"):
        reestimate(log, x="both")
