"""§3 models learned from flight logs (learning side: never imports aerobat.sim).

The main names are re-exported lazily, so that importing the package (the CLI does, to
build its parser) does not compile or load the Numba kernels::

    from aerobat.model import CrudeModelParams, crude_rollout
"""

from __future__ import annotations

from aerobat._lazy import lazy_getattr

_EXPORTS = {name: ("aerobat.model.crude_dynamics", name) for name in (
    "CrudeModelParams", "crude_jacobians", "crude_rollout", "crude_step")}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_getattr(__name__, _EXPORTS)
