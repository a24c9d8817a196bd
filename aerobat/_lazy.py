"""Lazy re-exports for package ``__init__`` modules (PEP 562).

A stage's package re-exports its main names without importing the modules that define
them, so that importing the package (the CLI does, to build its parser) stays cheap: no
Numba kernels, no world.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_getattr(package: str, exports: dict[str, tuple[str, str]]) -> Callable:
    """A module ``__getattr__`` for ``package`` that imports ``exports[name] = (module,
    attribute)`` on first use; any other name is the usual AttributeError."""

    def __getattr__(name: str):
        if name in exports:
            mod, attr = exports[name]
            return getattr(importlib.import_module(mod), attr)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
