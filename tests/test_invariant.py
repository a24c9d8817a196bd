"""The one invariant: the learning side never imports the world (ARCHITECTURE.md)."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "aerobat"
LEARNING = ("estimation", "model", "trajectory", "control")
FORBIDDEN = ("aerobat.sim", "aerobat.pilot", "aerobat.experiments")


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    rel_pkg = ".".join(path.relative_to(PKG.parent).with_suffix("").parts[:-1])
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # resolve relative imports against the module's package
                base = rel_pkg.split(".")[: len(rel_pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield mod
            yield from (f"{mod}.{a.name}" for a in node.names)


def _learning_files():
    files = [f for stage in LEARNING for f in (PKG / stage).rglob("*.py")]
    return files or [pytest.param(None, marks=pytest.mark.skip(reason="no learning stages yet"))]


def _id(p):
    return str(p.relative_to(PKG)) if p else "none"


@pytest.mark.parametrize("path", _learning_files(), ids=_id)
def test_learning_side_does_not_import_the_world(path):
    bad = [m for m in _imports(path) if m.startswith(FORBIDDEN)]
    assert not bad, f"{path.relative_to(PKG.parent)} imports {bad}"


def test_checker_catches_a_violation(tmp_path):
    f = tmp_path / "aerobat" / "control" / "bad.py"
    f.parent.mkdir(parents=True)
    f.write_text("from aerobat.sim.dynamics import derivative\nimport aerobat.sim.params\n")
    global PKG
    old, PKG = PKG, tmp_path / "aerobat"
    try:
        found = [m for m in _imports(f) if m.startswith(FORBIDDEN)]
    finally:
        PKG = old
    assert "aerobat.sim.dynamics" in found and "aerobat.sim.params" in found
