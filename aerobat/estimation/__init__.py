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
from aerobat.estimation.pipeline import (
    LogEstimates,
    align_initial_state,
    causal_index,
    estimate_flight,
    log_extras,
)
from aerobat.estimation.smoother import SmootherResult, resample_x13, rts_linear, rts_smooth

__all__ = ["EkfConfig", "FilterHistory", "FilterResult", "Measurements", "OnlineFilter",
           "initial_covariance", "nominal_from_x13", "run_filter", "x13_from_nominal",
           "LogEstimates", "align_initial_state", "causal_index", "estimate_flight",
           "log_extras", "SmootherResult", "resample_x13", "rts_linear", "rts_smooth"]
