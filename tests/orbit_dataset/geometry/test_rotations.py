"""Rotations and poses: round trips on random inputs, and the Euler convention
checked against explicitly written rotation matrices (not scipy's)."""

import numpy as np
import pytest

from orbit_dataset.errors import ConventionError
from orbit_dataset.geometry.rotations import (
    check_pose,
    invert_pose,
    make_pose,
    nearest_rotation,
    pose_from_quaternion_translation,
    quaternion_from_rotation,
    quaternion_translation_from_pose,
    random_rotations,
    rotation_angle,
    rotation_from_quaternion,
    rotation_from_ypr,
    ypr_from_rotation,
)


def Ry(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rx(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Rz(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_ypr_matches_hand_written_matrices():
    rng = np.random.default_rng(1)
    for yaw, pitch, roll in rng.uniform(-180, 180, size=(50, 3)) * [1, 0.5, 1]:
        np.testing.assert_allclose(rotation_from_ypr(yaw, pitch, roll), Ry(yaw) @ Rx(pitch) @ Rz(roll), atol=1e-12)


def test_angle_meanings():
    z = np.array([0.0, 0.0, 1.0])
    # yaw > 0 turns the optical axis to the right (+x)
    np.testing.assert_allclose(rotation_from_ypr(90, 0, 0) @ z, [1, 0, 0], atol=1e-12)
    # pitch > 0 looks up (-y is up)
    np.testing.assert_allclose(rotation_from_ypr(0, 90, 0) @ z, [0, -1, 0], atol=1e-12)
    # roll > 0: the camera's right axis dips down (+y): clockwise seen from behind
    np.testing.assert_allclose(rotation_from_ypr(0, 0, 90) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_ypr_round_trip_random():
    rng = np.random.default_rng(2)
    ypr = np.stack([rng.uniform(-179, 179, 500), rng.uniform(-89, 89, 500), rng.uniform(-179, 179, 500)], -1)
    R = rotation_from_ypr(ypr[:, 0], ypr[:, 1], ypr[:, 2])
    np.testing.assert_allclose(ypr_from_rotation(R), ypr, atol=1e-9)


def test_rotation_round_trip_via_ypr():
    R = random_rotations(300, seed=3)
    ypr = ypr_from_rotation(R)
    np.testing.assert_allclose(rotation_from_ypr(ypr[:, 0], ypr[:, 1], ypr[:, 2]), R, atol=1e-9)


def test_quaternion_round_trip_and_order():
    R = random_rotations(300, seed=4)
    q = quaternion_from_rotation(R)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-12)
    np.testing.assert_allclose(rotation_from_quaternion(q), R, atol=1e-12)
    # scalar last: 90 deg about +z is (0, 0, sin 45, cos 45)
    np.testing.assert_allclose(quaternion_from_rotation(Rz(90)), [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)


def test_pose_inverse_and_composition():
    rng = np.random.default_rng(5)
    R = random_rotations(100, seed=5)
    t = rng.normal(size=(100, 3)) * 10
    a_from_b = make_pose(R, t)
    b_from_a = invert_pose(a_from_b)
    np.testing.assert_allclose(a_from_b @ b_from_a, np.broadcast_to(np.eye(4), (100, 4, 4)), atol=1e-12)
    np.testing.assert_allclose(invert_pose(b_from_a), a_from_b, atol=1e-12)
    q, tt = quaternion_translation_from_pose(a_from_b)
    np.testing.assert_allclose(pose_from_quaternion_translation(q, tt), a_from_b, atol=1e-12)
    x_b = rng.normal(size=3)
    x_a = a_from_b[0, :3, :3] @ x_b + a_from_b[0, :3, 3]
    np.testing.assert_allclose((b_from_a[0] @ np.append(x_a, 1))[:3], x_b, atol=1e-12)


def test_rotation_angle_is_clamped_and_correct():
    assert rotation_angle(np.eye(3)) == 0.0
    np.testing.assert_allclose(rotation_angle(Rx(30)), np.radians(30), atol=1e-12)
    # slightly non-orthonormal (trace > 3) must not give NaN
    assert rotation_angle(np.eye(3) * (1 + 1e-12)) == 0.0
    np.testing.assert_allclose(rotation_angle(Ry(180)), np.pi, atol=1e-7)


@pytest.mark.parametrize(
    "bad, fragment",
    [
        (np.eye(3) * 2, "not a rotation"),
        (np.diag([1.0, 1.0, -1.0]), "not a rotation"),
        (np.full((3, 3), np.nan), "NaN"),
        (np.eye(4), "shape"),
    ],
)
def test_check_rotation_errors(bad, fragment):
    with pytest.raises(ConventionError, match=fragment):
        ypr_from_rotation(bad)


def test_check_pose_errors_and_nearest_rotation():
    p = np.eye(4)
    p[3, 0] = 1
    with pytest.raises(ConventionError, match="last row"):
        check_pose(p)
    with pytest.raises(ValueError):  # ConventionError is a ValueError too
        rotation_from_quaternion([0, 0, 0, 0])
    noisy = random_rotations(10, seed=6) + 1e-3
    fixed = nearest_rotation(noisy)
    np.testing.assert_allclose(np.swapaxes(fixed, 1, 2) @ fixed, np.broadcast_to(np.eye(3), (10, 3, 3)), atol=1e-12)
    assert np.all(np.linalg.det(fixed) > 0)
