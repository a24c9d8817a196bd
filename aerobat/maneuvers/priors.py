"""Prior-knowledge annotations of a maneuver (§4 of the paper).

A :class:`Prior` is a function ``ρ(x)`` of the 13-state whose intended value
is zero, observed with noise of standard deviation ``std`` (the confidence in
the advice): "flip in place" (:class:`InPlace`), "loop in a vertical plane"
(:class:`VerticalPlane`), "hover" (:class:`InPlace` and :class:`Still`), ... The
trajectory learner adds ``0 = ρ(z_t) + noise``
as extra observations of the hidden trajectory at the time steps inside the
prior's window (:class:`Annotation`).

Every prior gives, for time-first states ``x`` (T, 13) (NED m, quaternion
body->world, m/s, rad/s):

* ``residual(x) -> (T, dim)`` in the prior's unit (m, m/s or dimensionless);
* ``jacobian(x) -> (T, dim, 12)``: the derivative with respect to the error
  state ``[δp, δθ, δv, δω]`` of :mod:`aerobat.geometry` (``q = q_x ⊗ exp(δθ)``);
* ``transformed(yaw, offset)``: the same prior for a maneuver flown after a
  rotation by ``yaw`` rad about world z, then a translation by ``offset`` (3,) m.

Residual functions are smooth except :class:`AltitudeBand` (piecewise linear,
zero inside the band).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from aerobat.maneuvers._rot import E_X, E_Z, rot_z, rotmat, skew


def _vec3(v, name: str) -> tuple[float, float, float]:
    a = np.asarray(v, float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {v!r}")
    return tuple(float(c) for c in a)


def _unit(v, name: str) -> tuple[float, float, float]:
    a = np.asarray(_vec3(v, name))
    n = np.linalg.norm(a)
    if n < 1e-9:
        raise ValueError(f"{name}: must be a non-zero vector, got {v!r}")
    return tuple(float(c) for c in a / n)


def _states(x) -> np.ndarray:
    x = np.asarray(x, float)
    if x.ndim != 2 or x.shape[1] != 13:
        raise ValueError(f"x: expected time-first states (T, 13), got shape {x.shape}")
    return x


def _check_std(std: float, cls: str) -> None:
    if not (np.isfinite(std) and std > 0):
        raise ValueError(f"{cls}.std: must be a positive number, got {std}")


@dataclasses.dataclass(frozen=True)
class Prior:
    """Base class; see the module docstring.  Every subclass has a ``std`` field (its
    default confidence, in the residual's unit) as its last field."""

    dim = 0

    def __post_init__(self) -> None:
        _check_std(self.std, type(self).__name__)

    def residual(self, x) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def jacobian(self, x) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def transformed(self, yaw: float, offset) -> Prior:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:
        return type(self).__name__


@dataclasses.dataclass(frozen=True)
class InPlace(Prior):
    """Position stays at ``center`` (3,) m NED along the world directions ``axes``.

    ``axes`` is a tuple of unit 3-vectors (rows); default all three world axes.
    Residual ``axes @ (p − center)`` m, dim = len(axes).  Default std 0.5 m.
    """

    center: tuple = (0.0, 0.0, 0.0)
    axes: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    std: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "center", _vec3(self.center, "InPlace.center"))
        if len(self.axes) == 0:
            raise ValueError("InPlace.axes: need at least one axis")
        object.__setattr__(self, "axes", tuple(_unit(a, "InPlace.axes") for a in self.axes))

    @property
    def dim(self) -> int:
        return len(self.axes)

    def residual(self, x):
        x = _states(x)
        return (x[:, 0:3] - np.asarray(self.center)) @ np.asarray(self.axes).T

    def jacobian(self, x):
        x = _states(x)
        J = np.zeros((x.shape[0], self.dim, 12))
        J[:, :, 0:3] = np.asarray(self.axes)
        return J

    def transformed(self, yaw, offset):
        Rz = rot_z(yaw)
        c = Rz @ np.asarray(self.center) + np.asarray(offset, float)
        return InPlace(center=c, axes=tuple(tuple(Rz @ np.asarray(a)) for a in self.axes),
                       std=self.std)

    def describe(self) -> str:
        return "in place" if self.dim == 3 else f"in place along {self.dim} axes"


@dataclasses.dataclass(frozen=True)
class Still(Prior):
    """The velocity stays zero (a hover: the helicopter holds still, not only near a
    point). Residual ``v`` (3,) m/s, world NED. Default std 0.2 m/s.

    Why it exists: with :class:`InPlace` alone, a hover phase only bounds the position,
    and the smoother may spend that freedom on a slow drift (measured: the learned flips
    climbed at 0.1 m/s through the first hover, to meet the last one's position).
    """

    std: float = 0.2

    dim = 3

    def residual(self, x):
        return _states(x)[:, 7:10].copy()

    def jacobian(self, x):
        x = _states(x)
        J = np.zeros((x.shape[0], 3, 12))
        J[:, :, 6:9] = np.eye(3)
        return J

    def transformed(self, yaw, offset):
        return self

    def describe(self) -> str:
        return "still"


@dataclasses.dataclass(frozen=True)
class VerticalPlane(Prior):
    """Position lies in the vertical plane through ``point`` (3,) m with horizontal unit
    ``normal`` (3,).  Residual ``normal · (p − point)`` m (dim 1).  Default std 0.3 m."""

    point: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 1.0, 0.0)
    std: float = 0.3
    dim = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "point", _vec3(self.point, "VerticalPlane.point"))
        n = np.asarray(_vec3(self.normal, "VerticalPlane.normal"))
        if abs(n[2]) > 1e-9 * max(1.0, np.linalg.norm(n)):
            raise ValueError(f"VerticalPlane.normal: must be horizontal (z = 0), got {self.normal}")
        object.__setattr__(self, "normal", _unit(n, "VerticalPlane.normal"))

    def residual(self, x):
        x = _states(x)
        return ((x[:, 0:3] - np.asarray(self.point)) @ np.asarray(self.normal))[:, None]

    def jacobian(self, x):
        x = _states(x)
        J = np.zeros((x.shape[0], 1, 12))
        J[:, 0, 0:3] = np.asarray(self.normal)
        return J

    def transformed(self, yaw, offset):
        Rz = rot_z(yaw)
        return VerticalPlane(point=Rz @ np.asarray(self.point) + np.asarray(offset, float),
                             normal=Rz @ np.asarray(self.normal), std=self.std)

    def describe(self) -> str:
        return "vertical plane"


@dataclasses.dataclass(frozen=True)
class FixedHeading(Prior):
    """The body x axis stays in the vertical plane of heading ``yaw`` rad.

    Residual ``l · (R(q) e_x)`` (dimensionless, dim 1) with ``l = (−sin ψ, cos ψ, 0)``
    the world direction to the right of the heading: ``sin`` of the heading error
    in level flight; zero throughout a flip about body y or a roll about body x
    (no singularity when the nose points up or down).  Also zero at heading
    ψ + π: the linearisation point disambiguates.  Default std 0.1.
    """

    yaw: float = 0.0
    std: float = 0.1
    dim = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        if not np.isfinite(self.yaw):
            raise ValueError(f"FixedHeading.yaw: must be finite, got {self.yaw}")

    def _l(self):
        return np.array([-np.sin(self.yaw), np.cos(self.yaw), 0.0])

    def residual(self, x):
        x = _states(x)
        R = rotmat(x[:, 3:7])
        return (R[:, :, 0] @ self._l())[:, None]

    def jacobian(self, x):
        x = _states(x)
        R = rotmat(x[:, 3:7])
        J = np.zeros((x.shape[0], 1, 12))
        # d(R exp(δθ) e_x) = R (δθ × e_x) = −R [e_x]× δθ
        J[:, 0, 3:6] = -np.einsum("i,tij,jk->tk", self._l(), R, skew(E_X))
        return J

    def transformed(self, yaw, offset):
        return FixedHeading(yaw=float(self.yaw + yaw), std=self.std)

    def describe(self) -> str:
        return "fixed heading"


@dataclasses.dataclass(frozen=True)
class AltitudeBand(Prior):
    """Altitude ``h = −z`` m (above the plane z = 0 of NED) stays in [min_alt, max_alt].

    Residual (m, dim 1): ``h_min − h`` below the band, ``h_max − h`` above it, 0
    inside (piecewise linear; its derivative w.r.t. δp_z is 1 outside, 0 inside).
    Default std 1 m.
    """

    min_alt: float = 0.0
    max_alt: float = 0.0
    std: float = 1.0
    dim = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.min_alt) and np.isfinite(self.max_alt)):
            raise ValueError("AltitudeBand.min_alt/max_alt: must be finite")
        if self.min_alt > self.max_alt:
            raise ValueError(f"AltitudeBand.min_alt: must be <= max_alt, got "
                             f"{self.min_alt} > {self.max_alt}")

    def residual(self, x):
        x = _states(x)
        h = -x[:, 2]
        r = np.where(h < self.min_alt, self.min_alt - h,
                     np.where(h > self.max_alt, self.max_alt - h, 0.0))
        return r[:, None]

    def jacobian(self, x):
        x = _states(x)
        h = -x[:, 2]
        J = np.zeros((x.shape[0], 1, 12))
        J[:, 0, 2] = ((h < self.min_alt) | (h > self.max_alt)).astype(float)
        return J

    def transformed(self, yaw, offset):
        dz = float(np.asarray(offset, float)[2])
        return AltitudeBand(min_alt=self.min_alt - dz, max_alt=self.max_alt - dz, std=self.std)

    def describe(self) -> str:
        return "altitude band"


@dataclasses.dataclass(frozen=True)
class BodyAxis(Prior):
    """The body axis ``body_axis`` (3,) points along the world direction ``direction`` (3,).

    Residual ``R(q) a − d`` (dimensionless, dim 3; its Jacobian has rank 2:
    rotations about the axis itself do not change it).  Default std 0.15.
    """

    body_axis: tuple = (0.0, 0.0, 1.0)
    direction: tuple = (0.0, 0.0, 1.0)
    std: float = 0.15
    dim = 3

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "body_axis", _unit(self.body_axis, "BodyAxis.body_axis"))
        object.__setattr__(self, "direction", _unit(self.direction, "BodyAxis.direction"))

    def residual(self, x):
        x = _states(x)
        R = rotmat(x[:, 3:7])
        return R @ np.asarray(self.body_axis) - np.asarray(self.direction)

    def jacobian(self, x):
        x = _states(x)
        R = rotmat(x[:, 3:7])
        J = np.zeros((x.shape[0], 3, 12))
        J[:, :, 3:6] = -R @ skew(self.body_axis)
        return J

    def transformed(self, yaw, offset):
        return dataclasses.replace(self, direction=tuple(rot_z(yaw) @ np.asarray(self.direction)))

    def describe(self) -> str:
        return "body axis"


@dataclasses.dataclass(frozen=True)
class Inverted(BodyAxis):
    """Inverted: the rotor axis (body z, "down" for the upright helicopter) points
    up (world −z).  A :class:`BodyAxis`; default std 0.1."""

    body_axis: tuple = tuple(E_Z)
    direction: tuple = (0.0, 0.0, -1.0)
    std: float = 0.1

    def describe(self) -> str:
        return "inverted"


@dataclasses.dataclass(frozen=True)
class Upright(BodyAxis):
    """Upright: body z along world +z (down).  A :class:`BodyAxis`; default std 0.1."""

    body_axis: tuple = tuple(E_Z)
    direction: tuple = (0.0, 0.0, 1.0)
    std: float = 0.1

    def describe(self) -> str:
        return "upright"


@dataclasses.dataclass(frozen=True)
class Circle(Prior):
    """Horizontal circle: distance from the vertical line through ``center`` (3,) m equals
    ``radius`` m.  Residual ``|p_xy − c_xy| − radius`` m (dim 1).  Default std 0.5 m."""

    center: tuple = (0.0, 0.0, 0.0)
    radius: float = 1.0
    std: float = 0.5
    dim = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "center", _vec3(self.center, "Circle.center"))
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"Circle.radius: must be positive, got {self.radius}")

    def residual(self, x):
        x = _states(x)
        d = x[:, 0:2] - np.asarray(self.center[:2])
        return (np.hypot(d[:, 0], d[:, 1]) - self.radius)[:, None]

    def jacobian(self, x):
        x = _states(x)
        d = x[:, 0:2] - np.asarray(self.center[:2])
        n = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        J = np.zeros((x.shape[0], 1, 12))
        J[:, 0, 0:2] = d / n[:, None]
        return J

    def transformed(self, yaw, offset):
        return Circle(center=rot_z(yaw) @ np.asarray(self.center) + np.asarray(offset, float),
                      radius=self.radius, std=self.std)

    def describe(self) -> str:
        return "circle"


@dataclasses.dataclass(frozen=True)
class Annotation:
    """A prior applied on the time window [t_start, t_end] s (sketch time, from 0).

    ``std`` is the confidence (the prior's unit); ``label`` names the segment it
    came from (e.g. ``"flips"`` or ``"airshow/3:loop"``).
    """

    prior: Prior
    t_start: float
    t_end: float
    std: float
    label: str = ""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.t_start) and np.isfinite(self.t_end)
                and self.t_end >= self.t_start):
            raise ValueError(f"Annotation.t_start/t_end: need t_start <= t_end, got "
                             f"{self.t_start}/{self.t_end}")
        _check_std(self.std, "Annotation")

    def active(self, t) -> np.ndarray:
        """Boolean mask (T,) of the times ``t`` (T,) s inside the window."""
        t = np.asarray(t, float)
        eps = 1e-9
        return (t >= self.t_start - eps) & (t <= self.t_end + eps)

    def residual(self, x) -> np.ndarray:
        """``prior.residual(x)`` (T, dim) (everywhere; combine with :meth:`active`)."""
        return self.prior.residual(x)

    def stretched(self, factor: float) -> Annotation:
        """The annotation on a time axis ``factor`` × as long (> 0): a sketch's window
        placed on a pilot's slower (> 1) or faster (< 1) rendition of the maneuver."""
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"Annotation.stretched: factor {factor!r} must be > 0")
        return dataclasses.replace(self, t_start=self.t_start * factor,
                                   t_end=self.t_end * factor)

    def shifted(self, dt: float, yaw: float = 0.0, offset=(0.0, 0.0, 0.0),
                label: str | None = None) -> Annotation:
        """The annotation of this maneuver flown ``dt`` s later, rotated and translated."""
        return Annotation(self.prior.transformed(yaw, offset), self.t_start + dt,
                          self.t_end + dt, self.std, self.label if label is None else label)


def hidden_time(annotations, sketch_duration_s: float, duration_s: float) -> list[Annotation]:
    """A sketch's ``annotations`` (sketch time, s) placed on a rendition of the maneuver
    that lasts ``duration_s`` s, e.g. trajectory learning's hidden time (the
    demonstrations' mean duration): every window stretched by the ratio (the pilot's
    tempo, assumed uniform; the alignment takes up the rest)."""
    if not (math.isfinite(sketch_duration_s) and sketch_duration_s > 0
            and math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"hidden_time: durations {sketch_duration_s!r} / {duration_s!r} s "
                         "must be > 0")
    f = duration_s / sketch_duration_s
    return [a.stretched(f) for a in annotations]


def annotate(prior: Prior, t_start: float, t_end: float, std: float | None = None,
             label: str = "") -> Annotation:
    """:class:`Annotation` with the prior's default std unless ``std`` is given."""
    return Annotation(prior, float(t_start), float(t_end),
                      float(prior.std if std is None else std), label)
