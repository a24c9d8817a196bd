"""Reward weights (§5.2): equal-magnitude initial weights and the trial-by-trial procedure.

The quadratic reward of :mod:`aerobat.control.cost` has one weight per named feature
(:data:`~aerobat.control.cost.HELI_FEATURES`: 12 squared error-state components, 4
squared stick deviations ``(u − u*)²`` and 4 squared stick changes ``(Δu)²``). Per step
the *feature values* are these squares (:func:`feature_values`); a flight's *feature
averages* are their means over time.

* :func:`initial_weights`: ``w_i = level / mean_i``, so that every weighted feature has
  about the same average magnitude ``level`` on the given flights (the paper's footnote h:
  "rescale the various reward features to have approximately the same magnitude").
* :func:`tune_weights`: the paper's hand procedure, mechanised. Each trial flies the
  controller with the current weights (a callback: this module never touches a plant),
  compares the autonomous flight's feature averages ``a_i`` with the expert
  demonstrations' ``e_i`` and moves the weight of the most different feature (largest
  ``|log(a_i / e_i)|``): up by ``step`` if the autonomous flight has more of it than
  the expert (larger errors or larger control use), down by ``step`` if less. Every
  trial is recorded (:class:`Trial`); the procedure stops when all ratios are within
  ``tolerance`` (a factor) or after ``max_trials`` flights, and returns the best trial
  (smallest largest log-ratio).

  One rule beyond the paper's text (optional, ``smoothing``): when a feature's weight was
  raised and on the next trial that feature is still the most different with a ratio
  that did not fall, more emphasis is not what it lacks -- the error is the closed loop's
  own oscillation (on a plant whose rotor and servos lag the model, a stiffer loop rings
  more). The procedure then undoes that raise and multiplies the ``smoothing`` weights
  (the stick-change features) by ``step``, which is what a human tuner does about a
  ringing loop. Measured on the learned tic-toc: the plain procedure doubled the roll-rate
  weight nine times while the roll-rate error stayed e^4.3 times the expert's.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from aerobat.control.cost import HELI_FEATURES, TrackingCost
from aerobat.geometry import state_difference_batch
from aerobat.io_utils import guarded_from_dict

__all__ = ["RewardWeights", "Trial", "TuningResult", "feature_values", "feature_averages",
           "initial_weights", "tracking_cost", "tune_weights", "next_weights"]


@dataclass(frozen=True, eq=False)
class RewardWeights:
    """The 20 constant reward weights (order :data:`HELI_FEATURES`; units the inverse
    squares of m, rad, m/s, rad/s, stick), plus ``terminal_factor`` × the state weights at
    the final knot of a horizon-limited target."""

    values: np.ndarray
    terminal_factor: float = 1.0

    def __post_init__(self) -> None:
        v = np.array(self.values, dtype=float)
        if v.shape != (len(HELI_FEATURES),):
            raise ValueError(f"RewardWeights.values: expected {len(HELI_FEATURES)} weights, "
                             f"got shape {v.shape}")
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError("RewardWeights.values: weights must be finite and >= 0")
        if not (math.isfinite(self.terminal_factor) and self.terminal_factor >= 0):
            raise ValueError(f"RewardWeights.terminal_factor: {self.terminal_factor} must be "
                             ">= 0")
        v.flags.writeable = False
        object.__setattr__(self, "values", v)

    @property
    def state(self) -> np.ndarray:
        return self.values[:12]

    @property
    def input(self) -> np.ndarray:
        return self.values[12:16]

    @property
    def rate(self) -> np.ndarray:
        return self.values[16:20]

    def to_dict(self) -> dict:
        return {"format": "aerobat.reward_weights/1",
                "weights": dict(zip(HELI_FEATURES, (float(x) for x in self.values),
                                    strict=True)),
                "terminal_factor": float(self.terminal_factor)}

    @classmethod
    @guarded_from_dict("RewardWeights")
    def from_dict(cls, d: Mapping) -> RewardWeights:
        """Inverse of :meth:`to_dict`; unknown or missing keys are an error."""
        keys = {"format", "weights", "terminal_factor"}
        if set(d) - keys:
            raise ValueError(f"reward weights: unknown key(s) {sorted(set(d) - keys)}")
        if d.get("format") != "aerobat.reward_weights/1":
            raise ValueError(f"reward weights: field 'format' is {d.get('format')!r}")
        w = d["weights"]
        if set(w) != set(HELI_FEATURES):
            raise ValueError(f"reward weights: field 'weights' has unknown/missing names "
                             f"{sorted(set(w) ^ set(HELI_FEATURES))}")
        return cls(np.array([float(w[n]) for n in HELI_FEATURES]),
                   float(d.get("terminal_factor", 1.0)))

    @classmethod
    def from_named(cls, named: Mapping[str, float], default: float | None = None,
                   terminal_factor: float = 1.0) -> RewardWeights:
        """From ``{feature name: weight}``; names missing take ``default`` (None: error)."""
        bad = set(named) - set(HELI_FEATURES)
        if bad:
            raise ValueError(f"weights: unknown feature(s) {sorted(bad)}")
        vals = []
        for n in HELI_FEATURES:
            if n in named:
                vals.append(float(named[n]))
            elif default is None:
                raise ValueError(f"weights: missing feature {n!r}")
            else:
                vals.append(float(default))
        return cls(np.array(vals), terminal_factor)

    def with_value(self, i: int, value: float) -> RewardWeights:
        v = self.values.copy()
        v[i] = value
        return RewardWeights(v, self.terminal_factor)


def tracking_cost(x_ref: np.ndarray, u_ref: np.ndarray, weights: RewardWeights,
                  u_prev: np.ndarray | None = None,
                  rate_ref: np.ndarray | None = None) -> TrackingCost:
    """Constant-weight helicopter :class:`TrackingCost` for ``x_ref`` (N+1, 13),
    ``u_ref`` (N, 4), with the Δu reference ``rate_ref`` (N, 4) (None: zeros)."""
    return TrackingCost.constant(x_ref, u_ref, weights.state, weights.input, weights.rate,
                                 u_prev=u_prev,
                                 w_terminal=weights.terminal_factor * weights.state,
                                 rate_ref=rate_ref)


def feature_values(x: np.ndarray, u: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
                   u_prev: np.ndarray | None = None) -> np.ndarray:
    """Per-step feature values (n, 20): squared error state of ``x`` (n, 13) against
    ``x_ref`` (n, 13) (``x ⊟ x_ref``), squared ``u − u_ref`` and squared ``Δu`` for
    sticks ``u`` (n, 4) (``u_prev`` (4,) before the first; None: ``u[0]``, zero change)."""
    x = np.ascontiguousarray(x, float)
    x_ref = np.ascontiguousarray(x_ref, float)
    u = np.asarray(u, float)
    u_ref = np.asarray(u_ref, float)
    n = u.shape[0]
    if x.shape != (n, 13) or x_ref.shape != (n, 13) or u.shape != (n, 4) or \
            u_ref.shape != (n, 4):
        raise ValueError(f"x/x_ref/u/u_ref: expected (n, 13)/(n, 13)/(n, 4)/(n, 4), got "
                         f"{x.shape}/{x_ref.shape}/{u.shape}/{u_ref.shape}")
    e = state_difference_batch(x_ref, x)
    prev = u[0] if u_prev is None else np.asarray(u_prev, float)
    du = np.diff(np.vstack([prev[None], u]), axis=0)
    return np.hstack([e * e, (u - u_ref) ** 2, du * du])


def feature_averages(x, u, x_ref, u_ref, u_prev=None) -> np.ndarray:
    """Mean over time (20,) of :func:`feature_values`."""
    return feature_values(x, u, x_ref, u_ref, u_prev).mean(axis=0)


def initial_weights(averages: np.ndarray | Sequence[np.ndarray], level: float = 1.0,
                    floor: float | None = None, terminal_factor: float = 1.0
                    ) -> RewardWeights:
    """Weights ``level / mean_i`` making every feature's weighted average ``level``.

    ``averages``: feature averages (20,), or several (k, 20) (e.g. one per demonstration;
    their mean is used). ``floor``: averages below it are raised to it (default 1e-6 of
    the largest positive average), so that a feature that never moved does not get an
    unbounded weight.
    """
    a = np.asarray(averages, float)
    if a.ndim == 2:
        a = a.mean(axis=0)
    if a.shape != (len(HELI_FEATURES),) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"averages: expected {len(HELI_FEATURES)} finite values >= 0, "
                         f"got shape {a.shape}")
    if not np.any(a > 0):
        raise ValueError("averages: all zero; no scale to normalise by")
    fl = 1e-6 * float(a.max()) if floor is None else float(floor)
    return RewardWeights(level / np.maximum(a, fl), terminal_factor)


@dataclass(frozen=True)
class Trial:
    """One trial of :func:`tune_weights`: the weights flown, the autonomous feature
    averages, the log-ratios ``log(a_i / e_i)`` against the expert, the feature moved
    (name, or "" when converged/last) and the factor applied to its weight."""

    index: int
    weights: dict
    autonomous: dict
    log_ratio: dict
    worst: float
    moved: str
    factor: float
    note: str = ""

    def to_dict(self) -> dict:
        return {"index": self.index, "weights": self.weights, "autonomous": self.autonomous,
                "log_ratio": self.log_ratio,
                "worst": self.worst if math.isfinite(self.worst) else None, "moved": self.moved,
                "factor": self.factor, "note": self.note}


@dataclass(frozen=True)
class TuningResult:
    """All trials in order, the best weights (smallest worst log-ratio) and its index."""

    trials: tuple[Trial, ...]
    best: RewardWeights
    best_index: int
    converged: bool
    expert: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"format": "aerobat.reward_tuning/1", "expert": self.expert,
                "trials": [t.to_dict() for t in self.trials], "best_index": self.best_index,
                "best": self.best.to_dict(), "converged": self.converged}


def _log_ratios(auto: np.ndarray, expert: np.ndarray, active: np.ndarray,
                eps: float, one_sided: np.ndarray | None = None) -> np.ndarray:
    r = np.log((auto + eps) / (expert + eps))
    if one_sided is not None:
        r = np.where(one_sided & (r < 0), 0.0, r)
    return np.where(active, r, 0.0)


def next_weights(weights: RewardWeights, autonomous: np.ndarray, expert: np.ndarray, *,
                 step: float = 2.0, active: np.ndarray | None = None, eps: float = 1e-12,
                 one_sided: np.ndarray | None = None):
    """One move of the procedure: ``(new weights, index moved, factor, log-ratios)``.

    The feature with the largest ``|log(a_i / e_i)|`` among ``active`` (bool (20,),
    default all) gets its weight multiplied by ``step`` if ``a_i > e_i`` (more error or
    control use than the expert), divided by it otherwise; for ``one_sided`` features
    (bool (20,)) having less than the expert is no difference."""
    a = np.asarray(autonomous, float)
    e = np.asarray(expert, float)
    act = np.ones(len(HELI_FEATURES), bool) if active is None else np.asarray(active, bool)
    r = _log_ratios(a, e, act, eps, one_sided)
    i = int(np.argmax(np.abs(r)))
    f = step if r[i] > 0 else 1.0 / step
    return weights.with_value(i, weights.values[i] * f), i, f, r


def tune_weights(fly: Callable[[RewardWeights], np.ndarray], expert: np.ndarray,
                 initial: RewardWeights, *, max_trials: int = 8, step: float = 2.0,
                 tolerance: float = 1.5, active: Sequence[str] | None = None,
                 one_sided: Sequence[str] = (), smoothing: Sequence[str] = (),
                 log: Callable[[Trial], None] | None = None, eps: float = 1e-12
                 ) -> TuningResult:
    """The trial-by-trial procedure of §5.2 (module docstring).

    ``fly(weights) -> feature averages (20,)`` flies one trial (return None or raise
    :class:`FloatingPointError` for a failed flight: that trial's weights are discarded
    and the last move is undone with half the step); ``expert`` (20,) the
    demonstrations' feature averages; ``active`` the feature names that may be moved
    (default all with a non-zero expert average); ``one_sided`` the names for which an
    autonomous average *below* the expert's is not a difference (e.g. tracking errors,
    when the goal is to fly better than the expert); ``smoothing`` the names raised when
    a raise did not lower its feature (module docstring; default none: the paper's
    procedure only); ``log(trial)`` is called after each.
    """
    e = np.asarray(expert, float)
    if e.shape != (len(HELI_FEATURES),) or not np.all(np.isfinite(e)) or np.any(e < 0):
        raise ValueError(f"expert: expected {len(HELI_FEATURES)} finite values >= 0")
    if not (step > 1 and tolerance >= 1 and max_trials >= 1):
        raise ValueError("step: must be > 1, tolerance >= 1, max_trials >= 1")
    if active is None:
        act = e > 0
    else:
        bad = set(active) - set(HELI_FEATURES)
        if bad:
            raise ValueError(f"active: unknown feature(s) {sorted(bad)}")
        act = np.array([n in active for n in HELI_FEATURES])
    bad = set(one_sided) - set(HELI_FEATURES)
    if bad:
        raise ValueError(f"one_sided: unknown feature(s) {sorted(bad)}")
    os_ = np.array([n in one_sided for n in HELI_FEATURES])
    bad = set(smoothing) - set(HELI_FEATURES)
    if bad:
        raise ValueError(f"smoothing: unknown feature(s) {sorted(bad)}")
    sm = np.array([n in smoothing for n in HELI_FEATURES])
    prev_r: np.ndarray | None = None  # log-ratios of the last good trial
    w = initial
    trials: list[Trial] = []
    best_i, best_worst, best_w = -1, math.inf, initial
    last_good: RewardWeights | None = None
    last_move: tuple[int, float] | None = None
    converged = False
    named = lambda v: dict(zip(HELI_FEATURES, (float(x) for x in v), strict=True))  # noqa: E731
    for k in range(max_trials):
        try:
            a = fly(w)
        except FloatingPointError:
            a = None
        if a is None or not np.all(np.isfinite(np.asarray(a, float))):
            note = "flight failed"
            if last_good is not None and last_move is not None:
                i, f = last_move
                f2 = math.sqrt(f) if f > 1 else 1.0 / math.sqrt(1.0 / f)
                if i < 0:  # the last move raised the stick-change weights
                    v = last_good.values.copy()
                    v[sm] *= f2
                    w_new = RewardWeights(v, last_good.terminal_factor)
                    note += "; undoing the last stick-change raise with half the step"
                else:
                    w_new = last_good.with_value(i, last_good.values[i] * f2)
                    note += f"; undoing the last move of {HELI_FEATURES[i]} with half the step"
                last_move = (i, f2)
            else:
                w_new = RewardWeights(w.values * 2.0, w.terminal_factor)
                note += "; no earlier trial: doubling every weight"
            tr = Trial(k, named(w.values), {}, {}, math.inf, "", 1.0, note)
            trials.append(tr)
            if log:
                log(tr)
            w = w_new
            continue
        a = np.asarray(a, float)
        r = _log_ratios(a, e, act, eps, os_)
        worst = float(np.max(np.abs(r)))
        if worst < best_worst:
            best_i, best_worst, best_w = k, worst, w
        if worst <= math.log(tolerance):
            converged = True
            tr = Trial(k, named(w.values), named(a), named(r), worst, "", 1.0, "converged")
            trials.append(tr)
            if log:
                log(tr)
            break
        w_new, i, f, _ = next_weights(w, a, e, step=step, active=act, eps=eps, one_sided=os_)
        j = None if last_move is None else last_move[0]
        if (sm.any() and f > 1 and j == i and last_move[1] > 1 and prev_r is not None
                and last_good is not None and r[i] >= prev_r[i] and not sm[i]):
            # raising feature i did not lower it: undo the raise, smooth the sticks instead
            v = last_good.values.copy()
            v[sm] *= step
            w_new = RewardWeights(v, w.terminal_factor)
            tr = Trial(k, named(w.values), named(a), named(r), worst, "stick changes", step,
                       f"{HELI_FEATURES[i]} did not fall after its weight rose: that raise "
                       "undone, the stick-change weights raised")
            trials.append(tr)
            if log:
                log(tr)
            last_move = (-1, step)  # relative to last_good (the trial before the raise)
            w = w_new
            continue
        tr = Trial(k, named(w.values), named(a), named(r), worst, HELI_FEATURES[i], f,
                   "more than the expert" if f > 1 else "less than the expert")
        trials.append(tr)
        if log:
            log(tr)
        last_good, last_move, prev_r = w, (i, f), r
        w = w_new
    if best_i < 0:
        best_w = initial
    return TuningResult(tuple(trials), best_w, best_i, converged, named(e))


def save_tuning(result: TuningResult, path) -> None:
    """Write :meth:`TuningResult.to_dict` as JSON (atomic)."""
    from aerobat.io_utils import atomic_write_json

    atomic_write_json(path, json.loads(json.dumps(result.to_dict())))
