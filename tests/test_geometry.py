"""Conventions module against SciPy's Rotation (a reference we did not write)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import settings as hsettings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from aerobat import geometry as g

hsettings.register_profile("aerobat", deadline=None)
hsettings.load_profile("aerobat")

finite = st.floats(-10.0, 10.0, allow_nan=False)
vec3 = arrays(np.float64, 3, elements=finite)
quat_raw = arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


def _scipy(q):
    return Rotation.from_quat(q[[1, 2, 3, 0]])  # SciPy is scalar-last


@given(quat_raw, vec3)
def test_rotate_matches_scipy(q, v):
    q = q / np.linalg.norm(q)
    np.testing.assert_allclose(g.rotate(q, v), _scipy(q).apply(v), atol=1e-12)
    np.testing.assert_allclose(g.rotate_inv(q, v), _scipy(q).inv().apply(v), atol=1e-12)
    np.testing.assert_allclose(g.quat_to_rotmat(q), _scipy(q).as_matrix(), atol=1e-12)


@given(quat_raw, quat_raw)
def test_hamilton_product_matches_scipy_composition(p, q):
    p, q = p / np.linalg.norm(p), q / np.linalg.norm(q)
    ref = (_scipy(p) * _scipy(q)).as_quat()[[3, 0, 1, 2]]
    out = g.quat_mul(p, q)
    assert min(np.abs(out - ref).max(), np.abs(out + ref).max()) < 1e-12


@given(arrays(np.float64, 3, elements=st.floats(-3.0, 3.0)))
def test_exp_log_round_trip_and_scipy(phi):
    q = g.quat_exp(phi)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14
    ref = Rotation.from_rotvec(phi).as_quat()[[3, 0, 1, 2]]
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12
    np.testing.assert_allclose(g.quat_log(q), Rotation.from_rotvec(phi).as_rotvec(), atol=1e-10)


@given(quat_raw)
def test_log_is_sign_safe(q):
    q = q / np.linalg.norm(q)
    phi = g.quat_log(q)
    assert np.linalg.norm(phi) <= np.pi + 1e-12
    assert g.quat_distance(g.quat_exp(phi), q) < 1e-7
    if abs(q[0]) > 1e-6:  # away from angle pi, where +-axis are the same rotation
        np.testing.assert_allclose(phi, g.quat_log(-q), atol=1e-12)


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_zyx_matches_scipy(roll, pitch, yaw):
    q = g.quat_from_euler(roll, pitch, yaw)
    ref = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()[[3, 0, 1, 2]]
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12
    np.testing.assert_allclose(g.quat_to_euler(q), [roll, pitch, yaw], atol=1e-7)


@given(quat_raw)
def test_rotmat_round_trip(q):
    q = q / np.linalg.norm(q)
    assert g.quat_distance(g.rotmat_to_quat(g.quat_to_rotmat(q)), q) < 1e-7


def test_quat_rate_matches_finite_difference_of_exp():
    rng = np.random.default_rng(1)
    q = g.quat_normalize(rng.normal(size=4))
    w = rng.normal(size=3)
    h = 1e-6
    fd = (g.quat_mul(q, g.quat_exp(w * h)) - g.quat_mul(q, g.quat_exp(-w * h))) / (2 * h)
    np.testing.assert_allclose(g.quat_rate(q, w), fd, atol=1e-8)


@settings(max_examples=50)
@given(quat_raw, arrays(np.float64, 12, elements=st.floats(-2.0, 2.0)))
def test_error_state_round_trip(q, e):
    e[3:6] *= 0.85  # round trip holds for rotation errors below pi (norm <= 2.95 here)
    x_ref = np.zeros(13)
    x_ref[3:7] = q / np.linalg.norm(q)
    x_ref[[0, 1, 2, 7, 8, 9, 10, 11, 12]] = np.arange(9.0)
    x = g.state_retract(x_ref, e)
    np.testing.assert_allclose(g.state_difference(x_ref, x), e, atol=1e-9)
    np.testing.assert_allclose(g.state_retract_batch(x_ref[None], e[None])[0], x)


def test_gravity_body_nose_up_pitch():
    # Pitched nose up by 90 deg: gravity (down in NED) points along -x body (backwards).
    q = g.quat_from_euler(0.0, np.pi / 2, 0.0)
    np.testing.assert_allclose(g.gravity_body(q), [-g.GRAVITY, 0.0, 0.0], atol=1e-12)


def test_normalize_rejects_zero():
    with pytest.raises(ValueError):
        g.quat_normalize(np.zeros(4))
