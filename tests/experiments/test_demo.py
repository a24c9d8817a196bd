"""``aerobat demo --quick``: the whole pipeline end to end (corpus → model → demonstrations
→ learned trajectory → autonomous and hand-coded flights → report), small."""

import json

from aerobat.cli import main


def test_demo_quick_runs_the_pipeline(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("AEROBAT_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "demo"
    rc = main(["demo", "--quick", "--out", str(out)])
    m = json.loads((out / "metrics.json").read_text())
    f = m["maneuvers"]["flips"]
    # the learned flips fly (exit 0), closer to the intent than either demonstration
    assert rc == 0 and f["crashed"] is False
    assert 0 < f["rms_pos_autonomous_m"] < min(f["rms_pos_demos_m"]), f
    for k in ("rms_pos_autonomous_m", "rms_pos_handcoded_m", "rms_pos_demos_m",
              "mean_abs_collective_autonomous", "mean_abs_collective_handcoded",
              "handcoded_crashed", "crashed", "rms_att_autonomous_rad", "rms_att_handcoded_rad"):
        assert k in f
    assert len(f["rms_pos_demos_m"]) == 2
    assert 0 < f["mean_abs_collective_autonomous"] <= 1
    # the corpus model and the learned trajectory were really built (no stand-ins)
    assert list((tmp_path / "cache" / "models").glob("crude-*.json"))
    text = capsys.readouterr().out
    assert "report:" in text and str(out / "report.md") in text
    assert (out / "flips.png").exists() and (out / "report.md").exists()
