"""The tracking cost of §5.2: quadratic on the error state, the inputs and their changes.

Stage cost at step t (0 ≤ t < T), terminal cost at T::

    l_t = ½ Σ_i w_state[t, i] e_t[i]² + ½ Σ_j w_input[t, j] (u_t − u*_t)[j]²
          + ½ Σ_j w_rate[t, j] (u_t − u_{t−1} − r_t)[j]²
    l_T = ½ Σ_i w_state[T, i] e_T[i]²

with ``e_t = x_t ⊟ x*_t`` the error state (12 for the helicopter: δp m, δθ rad
(body rotation vector of x*⁻¹ ⊗ x), δv m/s, δω rad/s) and ``u_{−1} = u_prev``
the input applied before the horizon; ``r_t = rate_ref[t]`` is the Δu reference (zero:
penalise any stick change; the target's own u*_t − u*_{t−1}: penalise deviation from
the desired control velocities, as §6.3 describes the paper's cost). The Δu term is
handled by augmenting the solver's state with the previous input (ndx + nu error dimensions). One
weight per named feature: 12 + 4 + 4 = 20 for the helicopter
(:data:`HELI_FEATURES`); all weights are time-varying (time-first arrays).
Derivatives (analytic, in the solver): ∇ = Jᵀ W e with J = J_r⁻¹ on the
rotation block (exact gradient), Gauss–Newton Hessian Jᵀ W J.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aerobat.geometry import state_difference_batch

HELI_STATE_FEATURES = (
    "north", "east", "down",
    "roll_error", "pitch_error", "yaw_error",
    "v_north", "v_east", "v_down",
    "roll_rate", "pitch_rate", "yaw_rate",
)
"""Names of the 12 error-state features (units m, rad, m/s, rad/s)."""
HELI_INPUT_FEATURES = ("u1_lateral", "u2_longitudinal", "u3_tail", "u4_collective")
HELI_RATE_FEATURES = tuple(f"d{n}" for n in HELI_INPUT_FEATURES)
HELI_FEATURES = HELI_STATE_FEATURES + HELI_INPUT_FEATURES + HELI_RATE_FEATURES
"""All 20 feature names, in the order of :meth:`TrackingCost.feature_weights`."""


def _as(a, shape, name):
    a = np.ascontiguousarray(a, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite")
    return a


@dataclasses.dataclass(frozen=True)
class TrackingCost:
    """Time-varying quadratic tracking cost (see module docstring).

    Shapes: ``x_ref`` (T+1, nx), ``u_ref`` (T, nu), ``w_state`` (T+1, ndx),
    ``w_input`` (T, nu), ``w_rate`` (T, nu) (all zeros: no Δu term, no state
    augmentation), ``u_prev`` (nu,), ``rate_ref`` (T, nu) the Δu reference (None:
    zeros). Weights must be ≥ 0.
    """

    x_ref: np.ndarray
    u_ref: np.ndarray
    w_state: np.ndarray
    w_input: np.ndarray
    w_rate: np.ndarray
    u_prev: np.ndarray
    rate_ref: np.ndarray | None = None

    def __post_init__(self) -> None:
        x_ref = np.ascontiguousarray(self.x_ref, dtype=float)
        u_ref = np.ascontiguousarray(self.u_ref, dtype=float)
        if x_ref.ndim != 2 or u_ref.ndim != 2 or x_ref.shape[0] != u_ref.shape[0] + 1:
            raise ValueError(f"x_ref/u_ref: expected (T+1, nx)/(T, nu), got {x_ref.shape}/"
                             f"{u_ref.shape}")
        T, nu = u_ref.shape
        ws = np.ascontiguousarray(self.w_state, dtype=float)
        if ws.ndim != 2 or ws.shape[0] != T + 1:
            raise ValueError(f"w_state: expected shape ({T + 1}, ndx), got {ws.shape}")
        fields = {
            "x_ref": _as(x_ref, x_ref.shape, "x_ref"),
            "u_ref": _as(u_ref, (T, nu), "u_ref"),
            "w_state": _as(ws, ws.shape, "w_state"),
            "w_input": _as(self.w_input, (T, nu), "w_input"),
            "w_rate": _as(self.w_rate, (T, nu), "w_rate"),
            "u_prev": _as(self.u_prev, (nu,), "u_prev"),
            "rate_ref": (np.zeros((T, nu)) if self.rate_ref is None
                         else _as(self.rate_ref, (T, nu), "rate_ref")),
        }
        for k in ("w_state", "w_input", "w_rate"):
            if np.any(fields[k] < 0):
                raise ValueError(f"{k}: weights must be non-negative")
        for k, v in fields.items():
            object.__setattr__(self, k, v)

    @property
    def horizon(self) -> int:
        """Number of control steps T."""
        return self.u_ref.shape[0]

    @property
    def uses_rate(self) -> bool:
        """True when any Δu weight is non-zero (the solver then augments the state)."""
        return bool(np.any(self.w_rate > 0))

    @classmethod
    def constant(cls, x_ref, u_ref, w_state, w_input, w_rate=None, u_prev=None,
                 w_terminal=None, rate_ref=None) -> TrackingCost:
        """Cost with time-invariant weights: ``w_state`` (ndx,), ``w_input`` (nu,),
        ``w_rate`` (nu,) (None: zeros), ``w_terminal`` (ndx,) (None: ``w_state``);
        ``u_prev`` (nu,) defaults to ``u_ref[0]``; ``rate_ref`` (T, nu) the Δu reference
        (None: zeros)."""
        x_ref = np.asarray(x_ref, float)
        u_ref = np.asarray(u_ref, float)
        T, nu = u_ref.shape
        ws = np.asarray(w_state, float)
        wt = ws if w_terminal is None else np.asarray(w_terminal, float)
        W = np.empty((T + 1, ws.shape[0]))
        W[:T] = ws
        W[T] = wt
        wr = np.zeros(nu) if w_rate is None else np.asarray(w_rate, float)
        up = u_ref[0] if u_prev is None else np.asarray(u_prev, float)
        return cls(x_ref, u_ref, W, np.tile(np.asarray(w_input, float), (T, 1)),
                   np.tile(wr, (T, 1)), up, rate_ref)

    def feature_weights(self, t: int) -> dict[str, float]:
        """The 20 named weights at step ``t`` (helicopter costs only)."""
        if self.w_state.shape[1] != 12 or self.u_ref.shape[1] != 4:
            raise ValueError("feature_weights: only defined for the 12/4 helicopter cost")
        vals = np.concatenate([self.w_state[t], self.w_input[min(t, self.horizon - 1)],
                               self.w_rate[min(t, self.horizon - 1)]])
        return dict(zip(HELI_FEATURES, (float(v) for v in vals), strict=True))


def evaluate_cost(cost: TrackingCost, xs: np.ndarray, us: np.ndarray,
                  helicopter: bool = False) -> float:
    """Total cost of ``xs`` (T+1, nx), ``us`` (T, nu), in plain NumPy.

    ``helicopter``: use ``geometry.state_difference`` (13-state) for the error,
    else the vector difference. A reference implementation for tests and
    for comparing solvers; the solvers evaluate the same sum in compiled code.
    """
    xs = np.asarray(xs, float)
    us = np.asarray(us, float)
    T = cost.horizon
    if helicopter:
        e = state_difference_batch(cost.x_ref, np.ascontiguousarray(xs))
    else:
        e = xs - cost.x_ref
    total = 0.5 * float(np.sum(cost.w_state[: T + 1] * e * e))
    du = us - cost.u_ref
    total += 0.5 * float(np.sum(cost.w_input * du * du))
    prev = np.vstack([cost.u_prev[None], us[:-1]])
    d = us - prev - cost.rate_ref
    total += 0.5 * float(np.sum(cost.w_rate * d * d))
    return total
