"""Model files: a learned §3 model as readable, versioned JSON.

Format ``aerobat.model/1`` (one JSON object, written atomically)::

    {
      "format": "aerobat.model/1",
      "kind": "body-acceleration",
      "feature_set": "paper" | "rich",
      "dt_s": 0.05,                       # discrete step of the model, s
      "gravity": "body frame, coefficient fixed at 1",
      "coefficients": [                   # every free coefficient, in equation order
        {"equation": "az", "term": "u4", "paper_name": "C_4", "value": -22.6,
         "std_error": 0.48, "unit": "m/s^2"}, ...],
      "noise_std": {"ax": {"value": 1.2, "unit": "m/s^2"}, ...},   # per equation
      "fit": {...}                        # options, differentiation, data, diagnostics
    }

Equations ``ax, ay, az`` predict the body-frame linear acceleration minus
gravity in the body frame (m/s²), ``wx, wy, wz`` the body angular acceleration
(rad/s²); terms are those of :data:`aerobat.model.features.LIBRARY`. Unknown
keys (at the top level, in a coefficient or in a noise entry), missing keys, a
term outside the feature set, a repeated coefficient or a wrong unit are
errors: :class:`ModelFileError` with one line naming the file.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from aerobat.io_utils import atomic_write_json
from aerobat.model.features import EQUATION_UNITS, EQUATIONS, LIBRARY, NL, feature_set
from aerobat.model.fit import PAPER_NAMES, BodyAccelModel, _coef_unit

__all__ = ["FORMAT", "ModelFileError", "load_model", "model_from_dict", "model_to_dict",
           "save_model"]

FORMAT = "aerobat.model/1"
_TOP = ("format", "kind", "feature_set", "dt_s", "gravity", "coefficients", "noise_std", "fit")
_COEF = ("equation", "term", "paper_name", "value", "std_error", "unit")
_GRAVITY = "body frame, coefficient fixed at 1"


class ModelFileError(ValueError):
    """An invalid model file or dict; one line naming the problem (and the file)."""


def model_to_dict(model: BodyAccelModel) -> dict:
    """The JSON object of ``model`` (format :data:`FORMAT`)."""
    return {
        "format": FORMAT,
        "kind": "body-acceleration",
        "feature_set": model.feature_set,
        "dt_s": float(model.dt),
        "gravity": _GRAVITY,
        "coefficients": model.coefficients(),
        "noise_std": {eq: {"value": float(model.noise_std[i]), "unit": EQUATION_UNITS[i]}
                      for i, eq in enumerate(EQUATIONS)},
        "fit": model.fit_info,
    }


MAX_COEFFICIENT = 1e6
"""Largest |coefficient| a model file may hold (SI units; a fit of this world's flights
is below 100): a larger one is a corrupt or mistyped file, and it would reach the
trajectory learner as a failing factorisation naming nothing."""


def _num(v, what: str) -> float:
    try:
        ok = not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(float(v))
    except OverflowError:
        ok = False
    if not ok:
        raise ModelFileError(f"{what}: expected a finite number, got {str(v)[:40]}")
    return float(v)


def _keys(d, expected, what: str) -> None:
    if not isinstance(d, dict):
        raise ModelFileError(f"{what}: expected a JSON object, got {type(d).__name__}")
    unknown = sorted(set(d) - set(expected))
    if unknown:
        raise ModelFileError(f"{what}: unknown key(s) {unknown}")
    missing = [k for k in expected if k not in d]
    if missing:
        raise ModelFileError(f"{what}: missing key(s) {missing}")


def model_from_dict(d: dict) -> BodyAccelModel:
    """Validate a model JSON object and build the :class:`BodyAccelModel`
    (:class:`ModelFileError`, one line, for anything invalid)."""
    try:
        return _model_from_dict(d)
    except ModelFileError:
        raise
    except (TypeError, KeyError, IndexError, ValueError, OverflowError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise ModelFileError(f"invalid content ({type(exc).__name__}: {first})") from None


def _model_from_dict(d: dict) -> BodyAccelModel:
    _keys(d, _TOP, "model")
    if d["format"] != FORMAT:
        raise ModelFileError(f"format: unknown version {d['format']!r}, expected {FORMAT!r}")
    if d["kind"] != "body-acceleration":
        raise ModelFileError(f"kind: {d['kind']!r}, expected 'body-acceleration'")
    if d["gravity"] != _GRAVITY:
        raise ModelFileError(f"gravity: {d['gravity']!r}, expected {_GRAVITY!r}")
    try:
        fs = feature_set(d["feature_set"])
    except ValueError as exc:
        raise ModelFileError(str(exc)) from None
    dt = _num(d["dt_s"], "dt_s")
    mask = fs.mask()
    theta = np.zeros((6, NL))
    se = np.zeros((6, NL))
    seen = np.zeros((6, NL), dtype=bool)
    if not isinstance(d["coefficients"], list):
        raise ModelFileError("coefficients: expected a list")
    for k, c in enumerate(d["coefficients"]):
        what = f"coefficients[{k}]"
        _keys(c, _COEF, what)
        if c["equation"] not in EQUATIONS:
            raise ModelFileError(f"{what}: unknown equation {c['equation']!r}")
        if c["term"] not in LIBRARY:
            raise ModelFileError(f"{what}: unknown term {c['term']!r}")
        i, j = EQUATIONS.index(c["equation"]), LIBRARY.index(c["term"])
        if not mask[i, j]:
            raise ModelFileError(f"{what}: term {c['term']!r} is not in equation "
                                 f"{c['equation']!r} of feature set {fs.name!r}")
        if seen[i, j]:
            raise ModelFileError(f"{what}: repeated coefficient {c['equation']}.{c['term']}")
        if c["unit"] != _coef_unit(i, j):
            raise ModelFileError(f"{what}: unit {c['unit']!r}, expected {_coef_unit(i, j)!r}")
        if c["paper_name"] != PAPER_NAMES.get((c["equation"], c["term"]), ""):
            raise ModelFileError(f"{what}: paper_name {c['paper_name']!r} does not match")
        theta[i, j] = _num(c["value"], f"{what}.value")
        if abs(theta[i, j]) > MAX_COEFFICIENT:
            raise ModelFileError(f"{what}.value: {theta[i, j]:.3g} for {c['equation']}."
                                 f"{c['term']} is beyond any physical helicopter "
                                 f"(|value| <= {MAX_COEFFICIENT:g} in SI units)")
        s = _num(c["std_error"], f"{what}.std_error")
        if s < 0:
            raise ModelFileError(f"{what}.std_error: {s} is negative")
        se[i, j] = s
        seen[i, j] = True
    if not np.array_equal(seen, mask):
        i, j = np.argwhere(mask & ~seen)[0]
        raise ModelFileError(f"coefficients: missing {EQUATIONS[i]}.{LIBRARY[j]}")
    _keys(d["noise_std"], EQUATIONS, "noise_std")
    noise = np.zeros(6)
    for i, eq in enumerate(EQUATIONS):
        _keys(d["noise_std"][eq], ("value", "unit"), f"noise_std.{eq}")
        if d["noise_std"][eq]["unit"] != EQUATION_UNITS[i]:
            raise ModelFileError(f"noise_std.{eq}.unit: expected {EQUATION_UNITS[i]!r}")
        noise[i] = _num(d["noise_std"][eq]["value"], f"noise_std.{eq}.value")
        if noise[i] < 0:
            raise ModelFileError(f"noise_std.{eq}.value: a standard deviation cannot be "
                                 f"negative, got {noise[i]:g}")
    if not isinstance(d["fit"], dict):
        raise ModelFileError("fit: expected a JSON object")
    try:
        return BodyAccelModel(fs.name, dt, theta, se, noise, d["fit"])
    except ValueError as exc:
        raise ModelFileError(str(exc).splitlines()[0]) from None


def save_model(model: BodyAccelModel, path: str | os.PathLike) -> Path:
    """Write ``model`` to ``path`` as JSON (atomically); returns the path."""
    return atomic_write_json(path, model_to_dict(model))


def load_model(path: str | os.PathLike) -> BodyAccelModel:
    """Read and validate a model file; errors are ``"<path>: <problem>"``."""
    name = os.fspath(path)
    if not os.path.exists(name):
        raise FileNotFoundError(f"{name}: no such model file")
    try:
        with open(name, encoding="utf-8") as f:
            d = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ModelFileError(f"{name}: not a readable JSON model file "
                             f"({type(exc).__name__}: {str(exc).splitlines()[0]})") from None
    try:
        return model_from_dict(d)
    except ModelFileError as exc:
        raise ModelFileError(f"{name}: {exc}") from None
