"""The rotation module's angle conventions and quaternion order against scipy's Euler sequences."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from liquidlab.nodes.world.rotation import (
    euler_to_matrix,
    euler_to_quat,
    matrix_to_euler,
    matrix_to_quat,
    quat_to_matrix,
    rotation_from_tilt,
    slerp,
    tilt_from_rotation,
)

RNG = np.random.default_rng(6)
ANGLES = np.column_stack([RNG.uniform(-180, 180, 200), RNG.uniform(-90, 90, 200), RNG.uniform(-180, 180, 200)])
EDGES = np.array(
    [[0, 0, 0], [180, 0, 0], [-179.99, 89.99, 0], [90, -89.99, 45], [179.99, 0.01, -179.99], [-45, 60, 179.99]]
)


def scipy_quat_wxyz(euler_deg):
    x, y, z, w = Rotation.from_euler("ZYX", euler_deg, degrees=True).as_quat()
    q = np.array([w, x, y, z])
    return -q if w < 0 else q


@pytest.mark.parametrize("euler", list(ANGLES[:50]) + list(EDGES))
def test_matrix_is_intrinsic_z_y_x(euler):
    expected = Rotation.from_euler("ZYX", euler, degrees=True).as_matrix()
    np.testing.assert_allclose(euler_to_matrix(euler), expected, atol=1e-12)


def test_reference_table_entries():
    # isotrak2-protocol.md 7: R31 = -sin(el), R21 = sin(az) cos(el), R32 = cos(el) sin(roll).
    az, el, roll = np.radians([30.0, 20.0, 10.0])
    r = euler_to_matrix([30.0, 20.0, 10.0])
    assert r[2, 0] == pytest.approx(-np.sin(el))
    assert r[1, 0] == pytest.approx(np.sin(az) * np.cos(el))
    assert r[2, 1] == pytest.approx(np.cos(el) * np.sin(roll))


@pytest.mark.parametrize("euler", list(ANGLES) + list(EDGES))
def test_quaternion_matches_scipy_with_w_first_and_non_negative(euler):
    np.testing.assert_allclose(euler_to_quat(euler), scipy_quat_wxyz(euler), atol=1e-12)


@pytest.mark.parametrize("euler", list(ANGLES) + list(EDGES))
def test_euler_round_trip_reproduces_the_rotation(euler):
    back = matrix_to_euler(euler_to_matrix(euler))
    np.testing.assert_allclose(euler_to_matrix(back), euler_to_matrix(euler), atol=1e-9)
    assert -90 <= back[1] <= 90 and -180 <= back[0] <= 180 and -180 <= back[2] <= 180


def test_gimbal_lock_keeps_the_rotation():
    for euler in ([30.0, 90.0, 10.0], [-120.0, -90.0, 50.0]):
        back = matrix_to_euler(euler_to_matrix(euler))
        np.testing.assert_allclose(euler_to_matrix(back), euler_to_matrix(euler), atol=1e-9)


def test_quat_to_matrix_normalises_and_matches_scipy():
    q = np.array([2.0, -0.4, 1.0, 0.3])  # not unit, as device quaternions may be
    expected = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    np.testing.assert_allclose(quat_to_matrix(q), expected, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(expected)), expected, atol=1e-12)


def test_slerp_is_the_constant_speed_great_arc():
    q0, q1 = euler_to_quat([0, 0, 0]), euler_to_quat([120, 0, 0])
    np.testing.assert_allclose(slerp(q0, q1, 0.25), euler_to_quat([30, 0, 0]), atol=1e-12)
    # -q1 is the same turn: slerp must take the short way and give the same result.
    np.testing.assert_allclose(slerp(q0, -q1, 0.5), euler_to_quat([60, 0, 0]), atol=1e-12)


def test_tilt_rotations_match_scipy():
    rng = np.random.default_rng(3)
    for phi, theta, psi in rng.uniform(-1.4, 1.4, (50, 3)):
        R = rotation_from_tilt(phi, theta, psi)
        ref = Rotation.from_euler("ZXY", [theta, phi, psi]).as_matrix()
        assert np.allclose(R, ref, atol=1e-14)
        assert np.allclose(tilt_from_rotation(R), [phi, theta, psi], atol=1e-12)
        q = matrix_to_quat(R)
        assert q[0] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        assert np.allclose(quat_to_matrix(q), R, atol=1e-14)
        ref_q = Rotation.from_matrix(R).as_quat(scalar_first=True)
        assert np.allclose(np.abs(q @ ref_q), 1.0)
