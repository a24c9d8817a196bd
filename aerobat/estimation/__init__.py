"""State estimation (§6.1, learning side): onboard error-state EKF and RTS smoother.

Consumes only measurement streams (IMU, magnetometer, camera fixes), never the
world's equations: ``aerobat.estimation`` must not import ``aerobat.sim``.
"""

from aerobat.estimation.ekf import (
    EkfConfig,
    FilterHistory,
    FilterResult,
    Measurements,
    OnlineFilter,
    initial_covariance,
    nominal_from_x13,
    run_filter,
    x13_from_nominal,
)

__all__ = ["EkfConfig", "FilterHistory", "FilterResult", "Measurements", "OnlineFilter",
           "initial_covariance", "nominal_from_x13", "run_filter", "x13_from_nominal"]
