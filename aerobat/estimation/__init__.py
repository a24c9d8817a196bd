"""State estimation (§6.1, learning side): onboard error-state EKF and RTS smoother.

Consumes only measurement streams (IMU, magnetometer, camera fixes), never the
world's equations: ``aerobat.estimation`` must not import ``aerobat.sim``. The main names
are re-exported lazily: importing the package (the CLI does, to build its parser) does
not load the Numba kernels.
"""

from __future__ import annotations

from aerobat._lazy import lazy_getattr

_EXPORTS = {
    **{n: ("aerobat.estimation.ekf", n) for n in (
        "EkfConfig", "FilterHistory", "FilterResult", "Measurements", "OnlineFilter",
        "initial_covariance", "nominal_from_x13", "run_filter", "x13_from_nominal")},
    **{n: ("aerobat.estimation.pipeline", n) for n in (
        "LogEstimates", "align_initial_state", "causal_index", "estimate_flight",
        "log_extras")},
    **{n: ("aerobat.estimation.smoother", n) for n in (
        "SmootherResult", "resample_x13", "rts_linear", "rts_smooth")},
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_getattr(__name__, _EXPORTS)
