"""Every bad input of the catalogue (tests/bad_input_cases.py) is rejected cleanly by the
command that reads it: exit 2 (configs: ValueError), one line naming the file or field,
nothing written or changed under the case's folder, nothing evaluated.

Also: no aerobat source loads pickles or evaluates strings as code.
"""

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bad_input_cases as B  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    return B.build_valid(tmp_path_factory.mktemp("valid"))


def test_catalogue_spans_every_file_type():
    kinds = {c.kind for c in B.CASES}
    assert {"flight log", "model", "learned trajectory", "demonstrations",
            "intended trajectory", "experiment metrics", "config", "output name"} <= kinds
    assert len({c.name for c in B.CASES}) == len(B.CASES) >= 30


@pytest.mark.parametrize("case", B.CASES, ids=[c.name for c in B.CASES])
def test_bad_input_is_rejected_cleanly(case, valid, tmp_path):
    r = B.run_case(case, valid, tmp_path)
    expected = "ValueError" if case.config else 2
    assert r["exit"] == expected, r
    assert r["lines"] == 1, r
    assert r["names"], r
    assert r["clean"], r


def test_valid_inputs_are_accepted(valid, tmp_path):
    """The cases' starting points read fine: the rejections come from the mutations."""
    from aerobat.cli import main
    from aerobat.viz.demos import load_demonstrations_dir

    assert main(["log", "csv", str(valid["log"]), str(tmp_path / "a.csv")]) == 0
    assert main(["log", "info", str(valid["flip"])]) == 0
    from aerobat.model.io import load_model
    from aerobat.trajectory.learned import load

    load_model(valid["model"])
    load(valid["traj"])
    logs, intended, manifest = load_demonstrations_dir(valid["demos"])
    assert len(logs) == 2 and intended is not None and manifest["maneuver"] == "flips"


# (pattern, why it is forbidden)
FORBIDDEN = [
    (re.compile(r"allow_pickle\s*=\s*True"), "loads pickles"),
    (re.compile(r"\bpickle\b"), "pickle module"),
    (re.compile(r"\b(cPickle|shelve|marshal|dill|cloudpickle)\b"), "pickle-like loader"),
    (re.compile(r"(?<![\w.])eval\s*\("), "evaluates a string as code"),
    (re.compile(r"(?<![\w.])exec\s*\("), "executes a string as code"),
    (re.compile(r"\byaml\.load\s*\("), "yaml.load can build arbitrary objects"),
]
# Reviewed exceptions: (file, stripped line). The one exec compiles the package's own
# kernel source (aerobat/control/_kernels.py's template, never user input) for a
# user-supplied dynamics function that cannot be imported by name.
ALLOWED = {
    ("aerobat/control/_kernels.py",
     'exec(compile(src.replace("cache=True", "cache=False"),'),
}


def _hits(text: str, rel: str):
    for n, line in enumerate(text.splitlines(), 1):
        for pat, why in FORBIDDEN:
            if pat.search(line) and (rel, line.strip()) not in ALLOWED:
                yield f"{rel}:{n}: {why}: {line.strip()}"


def test_no_pickle_or_eval_in_aerobat_sources():
    hits = []
    for p in sorted((ROOT / "aerobat").rglob("*.py")):
        rel = p.relative_to(ROOT).as_posix()
        hits += list(_hits(p.read_text(encoding="utf-8"), rel))
    assert not hits, "\n".join(hits)


def test_every_np_load_forbids_pickles():
    bad = []
    for p in sorted((ROOT / "aerobat").rglob("*.py")):
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\bnp\.load\s*\(", line) and "allow_pickle=False" not in line:
                bad.append(f"{p.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_the_scanner_catches_what_it_forbids():
    """The scan is not vacuous: each pattern fires on a sample and not on look-alikes."""
    samples = ["np.load(f, allow_pickle=True)", "import pickle", "x = eval(s)",
               "exec(code)", "import marshal", "yaml.load(f)"]
    assert all(list(_hits(s, "x.py")) for s in samples)
    benign = ["np.load(f, allow_pickle=False)", "_eval(xf, u)", "spec.loader.exec_module(m)",
              "model.eval_at(t)", "# evaluation only"]
    assert not any(list(_hits(s, "x.py")) for s in benign)


def test_console_entry_point_exits_2_without_traceback(valid, tmp_path):
    """The installed command (not only ``main``): exit status 2, one line, no traceback."""
    import shutil
    import subprocess

    bad = tmp_path / "cut.npz"
    data = valid["log"].read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    exe = shutil.which("aerobat")
    cmd = [exe] if exe else [sys.executable, "-m", "aerobat.cli"]
    out = tmp_path / "out"
    out.mkdir()
    r = subprocess.run(cmd + ["log", "csv", str(bad), str(out / "x.csv")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "cut.npz" in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert list(out.iterdir()) == []


def test_pickle_payload_would_run_if_loaded(valid, tmp_path, monkeypatch):
    """The pickled cases are not vacuous: loading them with pickles allowed runs the payload
    (``touch EVALUATED``); the readers (allow_pickle=False) never do."""
    import numpy as np

    monkeypatch.chdir(tmp_path)
    p = B._pickled(valid["log"], tmp_path / "p.npz", "metadata")
    with np.load(p, allow_pickle=False) as z:
        with pytest.raises(ValueError):
            z["metadata"]
    assert not (tmp_path / "EVALUATED").exists()
    with np.load(p, allow_pickle=True) as z:
        z["metadata"]
    assert (tmp_path / "EVALUATED").exists()
