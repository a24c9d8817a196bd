"""The command line: help everywhere, the hover showcase, bad input exits 2."""

import subprocess
import sys

import pytest

from aerobat.cli import build_parser, main

COMMANDS = [[], ["demo"], ["maneuvers"], ["sim"], ["sim", "hover"], ["sim", "trim"], ["log"],
            ["log", "info"], ["log", "csv"], ["learn-model"], ["evaluate-model"]]


@pytest.mark.parametrize("cmd", COMMANDS)
def test_help_everywhere(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([*cmd, "--help"])
    assert exc.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_console_script_help():
    res = subprocess.run([sys.executable, "-m", "aerobat.cli", "--help"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and "sim" in res.stdout


def test_building_the_parser_loads_no_compiled_stage():
    """`aerobat --help` (and any bad-input error) is answered before Numba, SciPy, the world
    or a stage's kernels are imported: the package __init__s re-export lazily."""
    code = ("import sys; from aerobat.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'aerobat.sim.world', "
            "'aerobat.model.crude_dynamics', 'aerobat.estimation.ekf', 'aerobat.geometry', "
            "'aerobat.campaign.cells') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_the_lazy_packages_export_their_names():
    import aerobat.campaign as C
    import aerobat.estimation as E
    import aerobat.model as M
    from aerobat.trajectory import PRIOR_KINDS
    from aerobat.trajectory.model import PRIOR_KINDS as again

    for pkg in (C, E, M):
        for name in pkg.__all__:
            assert getattr(pkg, name) is not None
        with pytest.raises(AttributeError, match="no attribute"):
            pkg.not_a_name  # noqa: B018
    assert PRIOR_KINDS is again and "in-place" in PRIOR_KINDS


def test_python_dash_m_and_a_closed_pipe():
    res = subprocess.run([sys.executable, "-m", "aerobat", "--help"], capture_output=True,
                         text=True)
    assert res.returncode == 0 and "experiment" in res.stdout
    # the reader of the output leaves early (`aerobat maneuvers | head -1`): no traceback
    # (a listing longer than the pipe's buffer, so that the write does fail)
    code = ("import sys\nfrom aerobat import cli\n"
            "def big(args):\n    for _ in range(10**5):\n        print('x' * 100)\n"
            "cli._cmd_maneuvers = big\nsys.exit(cli.main(['maneuvers']))")
    proc = subprocess.Popen([sys.executable, "-c", code],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(10)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait() == 0 and "Traceback" not in err


def test_sim_hover_log_plot_and_log_commands(tmp_path, capsys):
    log, png, csv = tmp_path / "h.npz", tmp_path / "h.png", tmp_path / "h.csv"
    rc = main(["sim", "hover", "--seconds", "2", "--turbulence", "0.5",
               "--log", str(log), "--plot", str(png)])
    assert rc == 0
    assert log.stat().st_size > 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["log", "info", str(log)]) == 0
    assert main(["log", "csv", str(log), str(csv)]) == 0
    assert csv.read_text().splitlines()[0].startswith("t,")


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    assert main(["log", "info", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aerobat: error:") and "bad.npz" in err and "\n" not in err
    assert main(["sim", "hover", "--seconds", "-1"]) == 2
    assert main(["log", "info", str(tmp_path / "missing.npz")]) == 2


def test_maneuvers_lists_the_library(capsys):
    from aerobat import maneuvers

    assert main(["maneuvers"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(maneuvers.MANEUVERS)
    assert any(line.startswith("flips") for line in out)
