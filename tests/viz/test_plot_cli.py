"""``aerobat plot PATH``: dispatch by PATH, the estimate and flight figures, error branches."""

from __future__ import annotations

import sys
import types

import matplotlib.pyplot as plt
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerobat.cli import main
from aerobat.logs import FlightLog, save
from aerobat.sim.world import World, WorldConfig
from aerobat.viz.estimate import estimate_streams, plot_estimate

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def ekf_log():
    """1 s of open-loop trim sticks in the World on its EKF (with smoother)."""
    w = World(WorldConfig(max_duration_s=2.0), seed=4)
    for _ in range(20):
        assert w.step(w.hover_trim.u, 0.05).ok
    return w.to_log(maneuver="hover")


def _plain_log(T=50):
    t = np.arange(T) * 0.02
    x = np.zeros((T, 13))
    x[:, 3] = 1.0
    x[:, 0] = np.sin(t)
    return FlightLog(t=t, x=x, u=np.zeros((T, 4)), rate_hz=50.0, source="test")


def test_estimate_branch_writes_pngs_and_prints_paths(ekf_log, tmp_path, capsys):
    path = tmp_path / "f.npz"
    save(ekf_log, path)
    assert main(["plot", str(path)]) == 0
    printed = capsys.readouterr().out.split()
    want = [tmp_path / "f.estimate-0.png", tmp_path / "f.estimate-1.png"]
    assert printed == [str(p) for p in want]
    assert all(p.read_bytes()[:8] == PNG for p in want)
    out = tmp_path / "figs"
    out.mkdir()
    assert main(["plot", str(path), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["f.estimate-0.png", "f.estimate-1.png"]
    assert main(["plot", str(path), "--out", str(tmp_path / "one.png")]) == 0
    assert (tmp_path / "one-0.png").exists() and (tmp_path / "one-1.png").exists()


def test_plot_estimate_draws_errors_and_2sigma_bands_against_references(ekf_log):
    streams = estimate_streams(ekf_log)
    assert [s.name for s in streams] == ["filter", "smoother"]
    fig = plot_estimate(ekf_log)
    axes = np.array(fig.axes).reshape(4, 3)
    xt, ex = ekf_log.extras["x_true"], ekf_log.extras
    # position north error of the filter (= the log's x for a World log) by subtraction
    line = axes[0, 0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), ekf_log.x[:, 0] - xt[:, 0], atol=1e-12)
    # attitude error: rotation vector of R_true^T R_est, by SciPy ([x, y, z, w] order)
    for k, s in enumerate(("x_filter", "x_smoother")):
        est = ekf_log.x if s == "x_filter" else ex[s]
        rt = Rotation.from_quat(xt[:, [4, 5, 6, 3]])
        re = Rotation.from_quat(est[:, [4, 5, 6, 3]])
        ref = (rt.inv() * re).as_rotvec()
        for a in range(3):
            y = [ln for ln in axes[1, a].get_lines() if ln.get_label() in ("filter",
                                                                            "smoother")][k]
            np.testing.assert_allclose(y.get_ydata(), ref[:, a], atol=1e-9)
    # the bands: ±2 sqrt(P_ii) around zero, P from the log (velocity east, rate r)
    for (g, a), i in (((2, 1), 7), ((3, 2), 11)):
        polys = axes[g, a].collections
        assert len(polys) == 2
        for poly, key in zip(polys, ("P_filter_diag", "P_smoother_diag"), strict=True):
            v = poly.get_paths()[0].vertices
            assert np.isclose(v[:, 1].max(), 2 * np.sqrt(ex[key][:, i]).max())
            assert np.isclose(v[:, 1].min(), -2 * np.sqrt(ex[key][:, i]).max())
    plt.close(fig)


def test_smoother_as_x_logs_show_both_streams(ekf_log):
    import dataclasses

    ex = dict(ekf_log.extras)
    ex["x_filter"] = np.asarray(ekf_log.x)
    x = ex.pop("x_smoother")
    log = dataclasses.replace(ekf_log, x=x, extras=ex, info={**ekf_log.info,
                                                             "x_stream": "smoother"})
    s = estimate_streams(log)
    assert [a.name for a in s] == ["filter", "smoother"]
    np.testing.assert_array_equal(s[1].x, x)
    np.testing.assert_array_equal(s[1].P_diag, ex["P_smoother_diag"])


def test_flight_branch_for_a_plain_log(tmp_path, capsys):
    path = tmp_path / "plain.npz"
    save(_plain_log(), path)
    assert main(["plot", str(path)]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "plain.flight.png")]
    assert (tmp_path / "plain.flight.png").read_bytes()[:8] == PNG


def _npz(path, **arrays):
    np.savez(path, **arrays)
    return path


def test_unknown_or_missing_format_and_unreadable_files_exit_2(tmp_path, capsys):
    cases = [(_npz(tmp_path / "u.npz", format=np.array("acme.thing/3")), "acme.thing/3"),
             (_npz(tmp_path / "n.npz", t=np.zeros(3)), "format"),
             (_npz(tmp_path / "b.npz", format=np.array([1.0, 2.0])), "format")]
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    cases.append((junk, "not a readable"))
    for path, what in cases:
        capsys.readouterr()
        assert main(["plot", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(path) in err and what in err, err
    assert main(["plot", str(tmp_path / "missing.npz")]) == 2
    assert not list(tmp_path.glob("*.png"))


def test_bad_out_folder_exit_2_before_drawing(tmp_path, capsys):
    path = tmp_path / "plain.npz"
    save(_plain_log(), path)
    assert main(["plot", str(path), "--out", str(tmp_path / "nope" / "x.png")]) == 2
    assert "nope" in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.png"))


@pytest.mark.parametrize("module, make_path", [
    ("aerobat.viz.trajectory",
     lambda d: _npz(d / "lt.npz", format=np.array("aerobat.learned_trajectory/1"))),
    ("aerobat.viz.demos", lambda d: d),
])
def test_missing_branch_module_exit_2_naming_it(monkeypatch, tmp_path, capsys, module,
                                                make_path):
    d = tmp_path / "demos"
    d.mkdir()
    path = make_path(d)
    monkeypatch.setitem(sys.modules, module, None)  # import raises ModuleNotFoundError
    assert main(["plot", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and module in err and "not available" in err


@pytest.mark.parametrize("module, func, kind, make_path", [
    ("aerobat.viz.trajectory", "plot_learned", "learned",
     lambda d: _npz(d / "lt.npz", format=np.array("aerobat.learned_trajectory/1"))),
    ("aerobat.viz.demos", "plot_demonstrations_dir", "demos", lambda d: d / "flips"),
])
def test_branch_dispatch_calls_the_module_and_saves_every_figure(monkeypatch, tmp_path, capsys,
                                                                 module, func, kind, make_path):
    (tmp_path / "flips").mkdir()
    path = make_path(tmp_path)
    calls = []

    def fake(p):
        calls.append(p)
        return [plt.figure(), plt.figure()]

    fake_mod = types.ModuleType(module)
    setattr(fake_mod, func, fake)
    monkeypatch.setitem(sys.modules, module, fake_mod)
    assert main(["plot", str(path)]) == 0
    assert [str(c) for c in calls] == [str(path)]
    stem = path.name if path.is_dir() else path.stem
    want = [tmp_path / f"{stem}.{kind}-{i}.png" for i in range(2)]
    assert capsys.readouterr().out.split() == [str(p) for p in want]
    assert all(p.read_bytes()[:8] == PNG for p in want)


@pytest.mark.parametrize("cmd", [["plot"], ["estimate"]])
def test_help(cmd, capsys):
    from aerobat.cli import build_parser

    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([*cmd, "--help"])
    assert exc.value.code == 0 and "usage:" in capsys.readouterr().out
