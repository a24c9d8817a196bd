"""Geometry properties against SciPy's Rotation (a reference we did not write).

Complements tests/test_geometry.py (rotate, product, exp/log, Euler from angles, rotation
matrices, difference→retract): associativity, the inverse, norm and inner-product
preservation, retract→difference for arbitrary states, the batch kernels against the
scalar ones, the distance, the one-parameter subgroup, Euler angles of arbitrary
quaternions.
"""

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from aerobat import geometry as g

FAST = settings(max_examples=60, deadline=None)
quat_raw = arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(
    lambda q: np.linalg.norm(q) > 0.1)
vec3 = arrays(np.float64, 3, elements=st.floats(-10.0, 10.0))


def _unit(q):
    return q / np.linalg.norm(q)


def _scipy(q):
    return Rotation.from_quat(q[[1, 2, 3, 0]])


def _same_rotation(p, q, tol=1e-12):
    return min(np.abs(p - q).max(), np.abs(p + q).max()) < tol


@FAST
@given(quat_raw, quat_raw, quat_raw)
def test_product_is_associative_like_scipy(p, q, r):
    p, q, r = _unit(p), _unit(q), _unit(r)
    left = g.quat_mul(g.quat_mul(p, q), r)
    right = g.quat_mul(p, g.quat_mul(q, r))
    np.testing.assert_allclose(left, right, atol=1e-12)
    ref = (_scipy(p) * _scipy(q) * _scipy(r)).as_quat()[[3, 0, 1, 2]]
    assert _same_rotation(left, ref)


@FAST
@given(quat_raw, vec3)
def test_conjugate_is_the_inverse(q, v):
    q = _unit(q)
    np.testing.assert_allclose(g.quat_mul(q, g.quat_conj(q)), [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(g.quat_mul(g.quat_conj(q), q), [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(g.rotate(g.quat_conj(q), v), _scipy(q).inv().apply(v),
                               atol=1e-11)
    np.testing.assert_allclose(g.rotate_inv(q, g.rotate(q, v)), v, atol=1e-11)


@FAST
@given(quat_raw, vec3, vec3)
def test_rotation_preserves_norms_and_angles(q, v, w):
    q = _unit(q)
    rv, rw = g.rotate(q, v), g.rotate(q, w)
    assert abs(np.linalg.norm(rv) - np.linalg.norm(v)) < 1e-11
    assert abs(rv @ rw - v @ w) < 1e-10
    np.testing.assert_allclose(np.cross(rv, rw), g.rotate(q, np.cross(v, w)), atol=1e-9)
    R = g.quat_to_rotmat(q)
    assert abs(np.linalg.det(R) - 1.0) < 1e-12


@FAST
@given(quat_raw, quat_raw)
def test_distance_is_scipy_relative_angle(p, q):
    p, q = _unit(p), _unit(q)
    ref = (_scipy(p).inv() * _scipy(q)).magnitude()
    assert abs(g.quat_distance(p, q) - ref) < 1e-6
    assert abs(g.quat_distance(p, -p)) < 1e-6  # q and -q: the same rotation


@FAST
@given(arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)), st.floats(-1.5, 1.5),
       st.floats(-1.5, 1.5))
def test_exp_is_a_one_parameter_subgroup(axis, a, b):
    if np.linalg.norm(axis) < 1e-3:
        axis = np.array([0.0, 0.0, 1.0])
    n = _unit(axis)
    np.testing.assert_allclose(g.quat_mul(g.quat_exp(a * n), g.quat_exp(b * n)),
                               g.quat_exp((a + b) * n), atol=1e-12)
    q = g.quat_exp(a * n)
    np.testing.assert_allclose(g.quat_log(g.quat_conj(q)), -a * n, atol=1e-10)


@FAST
@given(quat_raw)
def test_euler_of_any_quaternion_matches_scipy(q):
    q = _unit(q)
    with warnings.catch_warnings():  # SciPy warns at gimbal lock; those are skipped below
        warnings.simplefilter("ignore", UserWarning)
        yaw, pitch, roll = _scipy(q).as_euler("ZYX")
    if abs(abs(pitch) - np.pi / 2) < 1e-3:  # gimbal lock: roll and yaw not unique
        return
    for got in (g.quat_to_euler(q), g.euler_batch(q[None])[0]):
        wrapped = (got - [roll, pitch, yaw] + np.pi) % (2 * np.pi) - np.pi  # ±π the same
        np.testing.assert_allclose(wrapped, 0.0, atol=1e-8)


def _state(q, a):
    x = np.empty(13)
    x[0:3], x[3:7], x[7:10], x[10:13] = a[0:3], _unit(q), a[3:6], a[6:9]
    return x


@FAST
@given(quat_raw, quat_raw, arrays(np.float64, 9, elements=st.floats(-50, 50)),
       arrays(np.float64, 9, elements=st.floats(-50, 50)))
def test_retract_of_difference_is_the_state(q_ref, q, a, b):
    x_ref, x = _state(q_ref, a), _state(q, b)
    e = g.state_difference(x_ref, x)
    assert np.linalg.norm(e[3:6]) <= np.pi + 1e-9
    back = g.state_retract(x_ref, e)
    np.testing.assert_allclose(back[[0, 1, 2, 7, 8, 9, 10, 11, 12]],
                               x[[0, 1, 2, 7, 8, 9, 10, 11, 12]], atol=1e-9)
    assert _same_rotation(back[3:7], x[3:7], tol=1e-7)
    # the rotation error is SciPy's rotation vector of x_ref⁻¹ x (up to the π ambiguity)
    rv = (_scipy(x_ref[3:7]).inv() * _scipy(x[3:7])).as_rotvec()
    if np.linalg.norm(rv) < np.pi - 1e-6:
        np.testing.assert_allclose(e[3:6], rv, atol=1e-8)


@FAST
@given(st.integers(1, 6), st.integers(0, 2**31))
def test_batch_kernels_equal_the_scalar_ones(n, seed):
    rng = np.random.default_rng(seed)
    qs = Rotation.random(2 * n, random_state=seed).as_quat()[:, [3, 0, 1, 2]]
    xr = np.array([_state(qs[i], rng.normal(size=9)) for i in range(n)])
    x = np.array([_state(qs[n + i], rng.normal(size=9)) for i in range(n)])
    e = rng.normal(size=(n, 12))
    db = g.state_difference_batch(xr, x)
    rb = g.state_retract_batch(xr, e)
    for i in range(n):
        np.testing.assert_allclose(db[i], g.state_difference(xr[i], x[i]), atol=1e-12)
        np.testing.assert_allclose(rb[i], g.state_retract(xr[i], e[i]), atol=1e-12)
