"""The README's Python example and every script in examples/ run as shipped."""

import re
import runpy
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert blocks, "README.md: no ```python block found"
    for code in blocks:
        namespace: dict = {}
        exec(compile(code, "README.md", "exec"), namespace)
    assert np.asarray(namespace["x_est"]).shape == (13,)  # (the block's last names)
    assert namespace["log"].x.shape[1] == 13


def test_every_example_script_is_tested():
    assert sorted(p.name for p in (ROOT / "examples").glob("*.py")) == ["pipeline.py"]


def test_pipeline_example_quick(capsys):
    """examples/pipeline.py --quick: every stage from Python; the flight completes and is
    closer to the intent than each of the expert's demonstrations."""
    mod = runpy.run_path(str(ROOT / "examples" / "pipeline.py"))
    out = mod["main"](["--quick"])
    assert out["maneuver"] == "flips" and out["status"] == "completed"
    assert len(out["rms_pos_demos_m"]) == 2 and out["tuning_trials"] >= 1
    assert 0 < out["rms_pos_to_intent_m"] < min(out["rms_pos_demos_m"])
    assert "RMS position error to the intent" in capsys.readouterr().out


def test_pipeline_example_refuses_an_unknown_maneuver():
    mod = runpy.run_path(str(ROOT / "examples" / "pipeline.py"))
    with pytest.raises(ValueError, match="cartwheel"):
        mod["main"](["--maneuver", "cartwheel", "--quick"])
