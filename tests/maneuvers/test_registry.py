"""Registry, parameters and their one-line errors."""

import dataclasses

import pytest

from aerobat import maneuvers as M
from aerobat.maneuvers import params as P

REQUIRED = {"hover", "inverted_hover", "flips", "rolls", "tictoc", "loop", "loop_pirouette",
            "split_s", "snap_roll", "stall_turn", "stall_turn_pirouette", "hurricane",
            "tail_in_funnel", "nose_in_funnel", "knife_edge", "airshow"}


def _one_line(e):
    return "\n" not in str(e.value)


def test_registry_has_the_library():
    assert set(M.MANEUVERS) == REQUIRED
    for name, m in M.MANEUVERS.items():
        assert m.name == name and m.description and "\n" not in m.description
        assert dataclasses.is_dataclass(m.params)
        with pytest.raises(dataclasses.FrozenInstanceError):
            m.params.__setattr__(dataclasses.fields(m.params)[0].name, 1.0)


def test_get_accepts_hyphens_and_rejects_unknown_names():
    assert M.get("stall-turn") is M.MANEUVERS["stall_turn"]
    assert M.get("Loop") is M.MANEUVERS["loop"]
    with pytest.raises(ValueError) as e:
        M.get("flipz")
    assert _one_line(e) and "'flipz'" in str(e.value)
    for name in REQUIRED:
        assert name in str(e.value)


def test_list_lines_one_per_maneuver():
    lines = M.list_lines()
    assert len(lines) == len(M.MANEUVERS)
    for line, name in zip(lines, M.MANEUVERS, strict=True):
        assert line.startswith(name) and "\n" not in line and " s " in line


def test_params_have_units_and_docs():
    for m in M.MANEUVERS.values():
        for name, value, unit, doc in M.params_table(m.params):
            assert unit and doc, (m.name, name)
            assert value == getattr(m.params, name)


@pytest.mark.parametrize("make, field", [
    (lambda: P.FlipsParams(rate=-1.0), "FlipsParams.rate"),
    (lambda: P.FlipsParams(rate=float("nan")), "FlipsParams.rate"),
    (lambda: P.FlipsParams(repetitions=2.5), "FlipsParams.repetitions"),
    (lambda: P.FlipsParams(repetitions=0), "FlipsParams.repetitions"),
    (lambda: P.FlipsParams(direction=0), "FlipsParams.direction"),
    (lambda: P.RollsParams(hover_s="1"), "RollsParams.hover_s"),
    (lambda: P.LoopParams(radius=1.0), "LoopParams.radius"),
    (lambda: P.LoopPirouetteParams(pirouette_rate=1.0), "LoopPirouetteParams.pirouette_rate"),
    (lambda: P.StallTurnPirouetteParams(climb_s=0.8), "StallTurnPirouetteParams.pirouette_rate"),
    (lambda: P.TicTocParams(envelope_s=3.0), "TicTocParams.envelope_s"),
    (lambda: P.FunnelParams(spin_up_s=10.0, laps=1, speed=20, radius=2),
     "FunnelParams.spin_up_s"),
    (lambda: P.KnifeEdgeParams(side=2), "KnifeEdgeParams.side"),
    (lambda: M.get("flips").with_params(rate=100.0), "FlipsParams.rate"),
])
def test_bad_parameters_rejected_with_one_line(make, field):
    with pytest.raises(ValueError) as e:
        make()
    assert str(e.value).startswith(field + ":") and _one_line(e)


def test_with_params_unknown_field_lists_valid():
    with pytest.raises(ValueError) as e:
        M.get("loop").with_params(radious=5.0)
    assert _one_line(e) and "'radious'" in str(e.value) and "radius" in str(e.value)


def test_with_params_changes_the_sketch():
    a = M.get("flips")
    b = a.with_params(repetitions=2)
    assert b.params.repetitions == 2 and a.params.repetitions == 4
    assert b.duration < a.duration


@pytest.mark.parametrize("kw, field", [
    ({"rate_hz": 0.0}, "rate_hz"), ({"rate_hz": 0.01}, "rate_hz"),
    ({"start": (0, 0, 0)}, "start"), ({"start": ((0, 0), 0.0)}, "start"),
    ({"start": ((0, 0, 0), float("inf"))}, "start"),
])
def test_bad_sketch_arguments(kw, field):
    with pytest.raises(ValueError) as e:
        M.get("hover").sketch(**kw)
    assert str(e.value).startswith(field) and _one_line(e)


def test_maneuvers_package_does_not_import_the_world():
    import ast
    from pathlib import Path

    root = Path(M.__file__).parent
    for f in root.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            assert not any(n.startswith(("aerobat.sim", "aerobat.pilot")) for n in names), f


def test_docs_table_is_current():
    from pathlib import Path

    from aerobat.maneuvers.library import markdown_table

    doc = Path(__file__).resolve().parents[2] / "docs" / "maneuvers.md"
    assert markdown_table() in doc.read_text()
