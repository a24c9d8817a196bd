"""``aerobat demonstrate`` / ``aerobat corpus`` through :func:`aerobat.cli.main`, and the
demonstrations plot.

References: the library functions the commands wrap (the files must hold what
:func:`demonstrations` / :func:`corpus` return for the same seed), the shipped plan
(the evaluation-only file must be it), the maneuver library's names.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from aerobat import maneuvers as M
from aerobat.cli import main
from aerobat.logs import load
from aerobat.pilot import corpus as C
from aerobat.pilot import demonstrate as Dm
from aerobat.pilot import intended as I


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    rc = main(["demonstrate", "hover", "--n", "2", "--seed", "3", "--out", str(out),
               "--rate", "50", "--wind", "0.5", "0", "0", "--turbulence", "0.2"])
    assert rc == 0
    return out


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("aerobat: error:") and "\n" not in err
    return err


@pytest.mark.parametrize("argv, needle", [
    (["demonstrate", "barrel_roll"], "valid: " + ", ".join(M.MANEUVERS)),
    (["demonstrate", "hover", "--n", "0"], "--n"),
    (["demonstrate", "hover", "--rate", "30"], "valid: 100, 50, 25, 20, 10, 5, 4, 2, 1"),
    (["demonstrate", "hover", "--turbulence", "-1"], "--turbulence"),
    (["demonstrate", "hover", "--seed", "-2"], "--seed"),
    (["demonstrate", "hover", "--estimator", "kalman"], "valid: ekf, noise, perfect"),
    (["demonstrate", "hover", "--x-stream", "raw"], "valid: smoother, filter"),
    (["corpus", "--minutes", "0"], "--minutes"),
    (["corpus", "--minutes", "1", "--rate", "7"], "valid: 100, 50"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, needle):
    assert main([*argv, "--out", str(tmp_path / "x")]) == 2
    assert needle in _one_line_error(capsys)
    assert not (tmp_path / "x").exists()


def test_demonstrate_writes_what_the_library_flies(demo_dir):
    manifest = json.loads((demo_dir / "manifest.json").read_text())
    assert manifest["demonstrations"] == ["demo_000.npz", "demo_001.npz"]
    assert manifest["intended"] == "evaluation_only/intended.npz"
    assert manifest["x_stream"] == "smoother"
    intended = Dm.intended_for("hover")
    truth = I.load(demo_dir / "evaluation_only" / "intended.npz")
    np.testing.assert_array_equal(truth.x_full, intended.x_full)
    from aerobat.sim.wind import WindConfig

    cfg = Dm.DemoConfig(wind=WindConfig(steady_mps=(0.5, 0.0, 0.0), turbulence=0.2,
                                        altitude_m=Dm.DEFAULT_WIND.altitude_m), rate_hz=50.0)
    ref = Dm.demonstrations(intended, 2, seed=3, config=cfg)
    for i, r in enumerate(ref):
        lg = load(demo_dir / f"demo_{i:03d}.npz")
        assert lg.maneuver == "hover" and lg.rate_hz == 50.0 and lg.source == "pilot"
        np.testing.assert_array_equal(lg.x, r.x)  # x: the smoother stream
        np.testing.assert_array_equal(lg.u, r.u)
        for k in ("x_filter", "x_true", "truth_tau_s", "truth_drift_m", "imu.gyro_radps",
                  "vision.p_m"):
            np.testing.assert_array_equal(lg.extras[k], r.extras[k])
        assert lg.info["truth"]["completed"] and "warp_amplitude" in lg.info["truth"]
        assert lg.info["config"]["wind"]["turbulence"] == 0.2


def test_corpus_command(tmp_path):
    out = tmp_path / "corpus"
    assert main(["corpus", "--minutes", "0.2", "--segment-s", "6", "--seed", "1",
                 "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    cfg = C.CorpusConfig(segment_s=6.0)
    ref = C.corpus(0.2, seed=1, config=cfg)
    assert len(manifest["segments"]) == len(ref) == 2
    for i, r in enumerate(ref):
        lg = load(out / f"segment_{i:03d}.npz")
        np.testing.assert_array_equal(lg.u, r.u)
        np.testing.assert_array_equal(lg.x, r.x)
        assert lg.info["x_stream"] == "smoother" and "x_filter" in lg.extras


def test_plot_demonstrations_dir(demo_dir):
    from aerobat.viz.demos import plot_demonstrations_dir

    figs = plot_demonstrations_dir(demo_dir)
    assert len(figs) == 2
    side, top = figs[0].axes
    # two thin demonstrations and the bold intended trajectory (plus its start marker)
    widths = sorted(ln.get_linewidth() for ln in side.lines if len(ln.get_xdata()) > 1)
    assert len(widths) == 3 and widths[-1] > 2 * widths[0]
    intended = I.load(demo_dir / "evaluation_only" / "intended.npz")
    bold = max(side.lines, key=lambda ln: ln.get_linewidth())
    np.testing.assert_allclose(bold.get_ydata(), -(intended.x[:, 2] - intended.x[0, 2]))
    bold_top = max(top.lines, key=lambda ln: ln.get_linewidth())
    np.testing.assert_allclose(bold_top.get_xdata(), intended.x[:, 1] - intended.x[0, 1])
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def test_plot_rejects_a_folder_without_demonstrations(tmp_path):
    from aerobat.viz.demos import plot_demonstrations_dir

    with pytest.raises(ValueError, match="no demonstrations"):
        plot_demonstrations_dir(tmp_path)
