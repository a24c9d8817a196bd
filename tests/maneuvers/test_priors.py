"""Prior residuals: Jacobians vs finite differences on the error-state manifold, frame
invariance, zero on the intents they annotate, validation."""

import numpy as np
import pytest

from aerobat import maneuvers as M
from aerobat.geometry import state_retract

RNG = np.random.default_rng(7)


def _random_states(n, rng):
    x = np.zeros((n, 13))
    x[:, 0:3] = rng.normal(0, 5, (n, 3))
    q = rng.normal(size=(n, 4))
    x[:, 3:7] = q / np.linalg.norm(q, axis=1)[:, None]
    x[:, 7:13] = rng.normal(0, 2, (n, 6))
    return x


PRIORS = [
    M.InPlace(center=(1.0, -2.0, -20.0)),
    M.InPlace(center=(0.0, 0.0, -5.0), axes=((0.0, 0.0, 1.0), (1.0, 1.0, 0.0))),
    M.VerticalPlane(point=(3.0, 1.0, -10.0), normal=(0.6, 0.8, 0.0)),
    M.FixedHeading(yaw=0.7),
    M.AltitudeBand(min_alt=-2.0, max_alt=3.0),
    M.BodyAxis(body_axis=(0, 0, 1), direction=(0, -1, 0)),
    M.Inverted(),
    M.Upright(),
    M.Circle(center=(2.0, 3.0, -25.0), radius=6.0),
    M.Still(),
]


@pytest.mark.parametrize("prior", PRIORS, ids=lambda p: type(p).__name__)
def test_jacobian_matches_finite_differences(prior):
    x = _random_states(6, RNG)
    J = prior.jacobian(x)
    r0 = prior.residual(x)
    assert r0.shape == (6, prior.dim) and J.shape == (6, prior.dim, 12)
    h = 1e-6
    for t in range(x.shape[0]):
        Jfd = np.empty((prior.dim, 12))
        for i in range(12):
            e = np.zeros(12)
            e[i] = h
            rp = prior.residual(state_retract(x[t], e)[None])[0]
            e[i] = -h
            rm = prior.residual(state_retract(x[t], e)[None])[0]
            Jfd[:, i] = (rp - rm) / (2 * h)
        np.testing.assert_allclose(J[t], Jfd, atol=1e-6)


@pytest.mark.parametrize("prior", PRIORS, ids=lambda p: type(p).__name__)
def test_transformed_prior_is_frame_invariant(prior):
    x = _random_states(5, RNG)
    yaw, off = 1.3, np.array([4.0, -7.0, 2.5])
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    xt = x.copy()
    xt[:, 0:3] = x[:, 0:3] @ Rz.T + off
    xt[:, 3:7] = np.stack([np.cos(yaw / 2) * x[:, 3] - np.sin(yaw / 2) * x[:, 6],
                           np.cos(yaw / 2) * x[:, 4] - np.sin(yaw / 2) * x[:, 5],
                           np.cos(yaw / 2) * x[:, 5] + np.sin(yaw / 2) * x[:, 4],
                           np.cos(yaw / 2) * x[:, 6] + np.sin(yaw / 2) * x[:, 3]], axis=1)
    xt[:, 7:10] = x[:, 7:10] @ Rz.T
    pt = prior.transformed(yaw, off)
    r, rt = prior.residual(x), pt.residual(xt)
    if isinstance(prior, M.BodyAxis | M.Still):  # a world vector: rotates with the frame
        np.testing.assert_allclose(rt, r @ Rz.T, atol=1e-12)
    else:
        np.testing.assert_allclose(rt, r, atol=1e-12)


def test_still_residual_is_the_world_velocity():
    x = np.zeros((2, 13))
    x[:, 3] = 1.0
    x[:, 7:10] = [[0.1, -0.2, 0.3], [0.0, 0.0, 0.0]]
    np.testing.assert_array_equal(M.Still().residual(x), x[:, 7:10])
    assert M.Still().std == 0.2 and M.Still().describe() == "still"
    flips = M.get("flips").sketch(rate_hz=20.0)
    still = [a for a in flips.annotations if isinstance(a.prior, M.Still)]
    assert [a.label for a in still] == ["hover", "hover"]  # the hovers before and after


def test_in_place_residual_closed_form():
    x = np.zeros((1, 13))
    x[0, 3] = 1.0
    x[0, 0:3] = [1.0, 2.0, -3.0]
    np.testing.assert_allclose(M.InPlace(center=(0, 0, 0)).residual(x), [[1.0, 2.0, -3.0]])
    band = M.AltitudeBand(min_alt=5.0, max_alt=10.0)
    xs = np.zeros((3, 13))
    xs[:, 3] = 1.0
    xs[:, 2] = [-3.0, -7.0, -12.0]  # altitudes 3, 7, 12
    np.testing.assert_allclose(band.residual(xs)[:, 0], [2.0, 0.0, -2.0])


@pytest.mark.parametrize("name", list(M.MANEUVERS))
def test_priors_hold_on_the_intent_anywhere(name):
    sk = M.get(name).sketch(50.0, start=((3.0, -4.0, -30.0), 0.7))
    assert len(sk.annotations) > 0
    for a, mask in zip(sk.annotations, sk.prior_masks(), strict=True):
        assert mask.any(), a
        if mask.any():
            np.testing.assert_allclose(a.residual(sk.x[mask]), 0.0, atol=1e-9,
                                       err_msg=f"{a.label} {a.prior.describe()}")


def test_in_place_prior_violated_by_moving_and_default_stds():
    sk = M.get("loop").sketch(50.0)
    p = M.InPlace(center=sk.x[0, 0:3])
    assert np.abs(p.residual(sk.x)).max() > 10.0
    flips = M.get("flips").priors
    stds = {a.label: a.std for a in flips if isinstance(a.prior, M.InPlace)}
    # "the helicopter should stay at a fixed position while it is flipping" (§4.2): as
    # tightly as the hovers around it; the tic-toc swings, and is held only loosely
    assert stds["flips"] == stds["hover"] == 0.3
    tictoc = {a.label: a.std for a in M.get("tictoc").priors if isinstance(a.prior, M.InPlace)}
    assert tictoc["tictoc"] > tictoc["hover"]


@pytest.mark.parametrize("make, field", [
    (lambda: M.VerticalPlane(normal=(0, 0, 1)), "VerticalPlane.normal"),
    (lambda: M.VerticalPlane(normal=(0, 0, 0)), "VerticalPlane.normal"),
    (lambda: M.InPlace(center=(0, 0)), "InPlace.center"),
    (lambda: M.AltitudeBand(min_alt=5, max_alt=1), "AltitudeBand.min_alt"),
    (lambda: M.Circle(radius=-1), "Circle.radius"),
    (lambda: M.FixedHeading(std=0.0), "FixedHeading.std"),
    (lambda: M.InPlace().residual(np.zeros((4, 12))), "x"),
])
def test_prior_validation_one_line(make, field):
    with pytest.raises(ValueError) as e:
        make()
    assert str(e.value).startswith(field) and "\n" not in str(e.value)


def test_annotations_stretched_to_the_pilots_tempo():
    sk = M.get("flips").sketch(20.0)
    placed = M.hidden_time(sk.annotations, sk.duration, 1.25 * sk.duration)
    for a, b in zip(sk.annotations, placed, strict=True):
        assert (b.t_start, b.t_end) == pytest.approx((1.25 * a.t_start, 1.25 * a.t_end))
        assert b.prior is a.prior and b.std == a.std and b.label == a.label
    assert max(b.t_end for b in placed) == pytest.approx(1.25 * sk.duration)
    # a window's mask follows the stretch: the last hover covers the rendition's end
    last = max(placed, key=lambda a: a.t_start)
    assert last.active([1.25 * sk.duration])[0] and not sk.annotations[-2].active(
        [1.25 * sk.duration])[0]


@pytest.mark.parametrize("call, msg", [
    (lambda a: a.stretched(0.0), "factor"),
    (lambda a: a.stretched(float("nan")), "factor"),
    (lambda a: M.hidden_time([a], 0.0, 1.0), "durations"),
    (lambda a: M.hidden_time([a], 1.0, -2.0), "durations"),
])
def test_stretch_validation(call, msg):
    a = M.annotate(M.Still(), 0.0, 1.0)
    with pytest.raises(ValueError, match=msg):
        call(a)
