"""Convention conversions: quaternions, rotation matrices, yaw, NED/ENU and FRD/FLU."""

import math

import numpy as np
import pytest

from standoff_mj import frames


def test_quaternion_matrix_round_trip_and_product():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q = tuple(q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1))
        r = frames.quat_to_mat(q)
        np.testing.assert_allclose(frames.mat_to_quat(r), q, atol=1e-12)  # w >= 0 form
        np.testing.assert_allclose(frames.quat_array_to_mat(np.array(q)).ravel(), r, atol=1e-15)
        p = tuple(rng.normal(size=4) / 2)
        n = math.sqrt(sum(c * c for c in p))
        p = tuple(c / n for c in p)
        # R(p q) = R(p) R(q): Hamilton product composes rotations.
        lhs = np.reshape(frames.quat_to_mat(frames.quat_mul(p, q)), (3, 3))
        rhs = np.reshape(frames.quat_to_mat(p), (3, 3)) @ np.reshape(r, (3, 3))
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_yaw_body_axis_and_wrap():
    q = frames.quat_from_yaw(2.0)
    assert frames.yaw_from_quat(q) == pytest.approx(2.0)
    assert frames.body_z_axis(q) == pytest.approx((0.0, 0.0, 1.0))
    assert frames.tilt_angle(q) == pytest.approx(0.0)
    assert frames.wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    assert frames.wrap_angle(-0.5) == pytest.approx(-0.5)


def test_ned_enu_and_frd_flu():
    # North 1, east 2, down 3 -> east 2, north 1, up -3; the map is its own inverse.
    np.testing.assert_allclose(frames.ned_to_enu([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(frames.enu_to_ned(frames.ned_to_enu([1.0, 2.0, 3.0])), [1, 2, 3])
    # Forward 1, right 2, down 3 -> forward 1, left -2, up -3.
    np.testing.assert_allclose(frames.frd_to_flu([[1.0, 2.0, 3.0]]), [[1.0, -2.0, -3.0]])
    np.testing.assert_allclose(frames.flu_to_frd(frames.frd_to_flu([1.0, 2.0, 3.0])), [1, 2, 3])
