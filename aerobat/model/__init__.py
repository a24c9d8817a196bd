"""§3 models learned from flight logs (learning side: never imports aerobat.sim)."""

from aerobat.model.crude_dynamics import (
    CrudeModelParams,
    crude_jacobians,
    crude_rollout,
    crude_step,
)

__all__ = ["CrudeModelParams", "crude_jacobians", "crude_rollout", "crude_step"]
