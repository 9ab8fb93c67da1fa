"""Device-to-world calibration: axes, units, zeroing, and no pose from bad numbers."""

import numpy as np
import pytest

from liquidlab.nodes.tracker.calibration import Calibration, CalibrationError
from liquidlab.nodes.world.rotation import euler_to_matrix, matrix_to_euler, quat_to_matrix

FORWARD, RIGHT, UP = np.array([0, 0, -1.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])


def world_rotation(cal, euler):
    _, q = cal.pose([0, 0, 0], euler)
    assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] >= 0
    return quat_to_matrix(q)


def test_device_axes_land_on_the_world_axes_in_metres():
    cal = Calibration()
    for device_cm, world_m in (([10, 0, 0], 0.1 * FORWARD), ([0, 10, 0], 0.1 * RIGHT), ([0, 0, 10], -0.1 * UP)):
        position, _ = cal.pose(device_cm, [0, 0, 0])
        np.testing.assert_allclose(position, world_m, atol=1e-15)


def test_euler_angles_turn_the_body_the_physical_way():
    cal = Calibration()
    # Azimuth +90 (clockwise seen from above): forward turns to the right.
    np.testing.assert_allclose(world_rotation(cal, [90, 0, 0]) @ FORWARD, RIGHT, atol=1e-12)
    # Elevation +30 raises the nose.
    np.testing.assert_allclose(
        world_rotation(cal, [0, 30, 0]) @ FORWARD, np.cos(np.pi / 6) * FORWARD + 0.5 * UP, atol=1e-12
    )
    # Roll +30 (clockwise seen from behind): the right side goes down.
    np.testing.assert_allclose(
        world_rotation(cal, [0, 0, 30]) @ RIGHT, np.cos(np.pi / 6) * RIGHT - 0.5 * UP, atol=1e-12
    )


def test_scale_offset_and_zero_here():
    cal = Calibration(scale=2.0, offset=[0.1, 0.8, -0.2])
    cal.zero_here([30, -5, 10], [40, 10, -20])
    position, q = cal.pose([30, -5, 10], [40, 10, -20])
    np.testing.assert_allclose(position, [0.1, 0.8, -0.2], atol=1e-15)
    np.testing.assert_allclose(q, [1, 0, 0, 0], atol=1e-12)
    position, _ = cal.pose([35, -5, 10], [40, 10, -20])  # 5 cm forward, doubled
    np.testing.assert_allclose(position, [0.1, 0.8, -0.2 - 0.1], atol=1e-15)


def test_after_zeroing_the_turn_since_zero_is_reported():
    cal = Calibration()
    cal.zero_here([0, 0, 0], [0, 0, 45])  # the hand holds the receiver rolled by 45 deg
    # A further 90 deg turn about the vertical, made in the reference frame.
    turned = matrix_to_euler(euler_to_matrix([90, 0, 0]) @ euler_to_matrix([0, 0, 45]))
    np.testing.assert_allclose(world_rotation(cal, turned) @ FORWARD, RIGHT, atol=1e-12)


@pytest.mark.parametrize(
    "position, euler",
    [([np.nan, 0, 0], [0, 0, 0]), ([0, 0, 0], [0, np.inf, 0]), ([0, 0], [0, 0, 0]), ([0, 0, -np.inf], [np.nan] * 3)],
)
def test_non_finite_or_misshapen_input_never_makes_a_pose(position, euler):
    assert Calibration().pose(position, euler) is None
    with pytest.raises(CalibrationError, match="zero here"):
        Calibration().zero_here(position, euler)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"axes": np.diag([1.0, 1.0, -1.0])}, "axes"),
        ({"axes": np.ones((3, 3))}, "axes"),
        ({"scale": 0.0}, "scale"),
        ({"offset": [0, np.nan, 0]}, "offset"),
    ],
)
def test_bad_parameters_are_named(kwargs, field):
    with pytest.raises(CalibrationError, match=f"calibration {field}"):
        Calibration(**kwargs)
