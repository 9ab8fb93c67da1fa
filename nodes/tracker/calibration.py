"""Tracker calibration, pure: device-frame samples to world poses (metres, quaternion).

The device frame is right-handed with +X forward, +Y right, +Z down (Polhemus); the world is
right-handed with +y up, metres (DESIGN.md 2.3). With the default axes, device forward is world
-z, device right is world +x and device down is world -y, so a viewer looking down -z sees the
tracker's motions the natural way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from liquidlab.nodes.world.checks import vector
from liquidlab.nodes.world.rotation import (
    euler_quat_tuple,
    euler_to_quat,
    matrix_to_quat,
    quat_product_tuple,
    quat_to_matrix,
)

#: World vectors of the device axes, as columns: X forward -> -z, Y right -> +x, Z down -> -y.
DEVICE_TO_WORLD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])


class CalibrationError(ValueError):
    """A calibration parameter that cannot describe a rigid mapping."""


def _finite_pose(
    position_cm: ArrayLike, euler_deg: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """(position, euler) as float arrays of shape (3,), or None if misshapen or not finite."""
    p, e = np.asarray(position_cm, dtype=float), np.asarray(euler_deg, dtype=float)
    if p.shape != (3,) or e.shape != (3,) or not all(map(math.isfinite, p.tolist() + e.tolist())):
        return None
    return p, e


@dataclass
class Calibration:
    """Maps a device pose to the world: p = offset + scale * A (p_cm - p0) / 100,
    R = A (R_dev R0^T) A^T.

    Parameters
    ----------
    axes : array_like, shape (3, 3), default: DEVICE_TO_WORLD
        A: world coordinates of the device X, Y, Z axes as columns; a rotation.
    scale : float, default: 1.0
        World metres per real metre of tracker motion (> 0).
    offset : array_like, shape (3,), default: (0, 0, 0)
        World position (m) of the reference point p0.

    Notes
    -----
    ``p0`` (cm, device) and ``R0`` (the device rotation taken as "level", kept as the
    quaternion ``q0``) start at the device origin and the identity; ``zero_here`` moves them
    to the current sample. The orientation is the rotation made since R0, expressed in world
    axes, so it does not depend on how the receiver is mounted on the hand.
    """

    axes: NDArray[np.float64] = field(default_factory=lambda: DEVICE_TO_WORLD.copy())
    scale: float = 1.0
    offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        a = self.axes = np.asarray(self.axes, dtype=float)
        if a.shape != (3, 3) or not np.all(np.isfinite(a)):
            raise CalibrationError(f"calibration axes: need a finite 3x3 matrix, got shape {a.shape}")
        if not np.allclose(a @ a.T, np.eye(3), atol=1e-9) or np.linalg.det(a) < 0:
            raise CalibrationError(
                "calibration axes: not a rotation (columns must be orthonormal and right-handed, det +1)"
            )
        self.offset = vector(self.offset, 3, "calibration offset", CalibrationError)
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise CalibrationError(f"calibration scale: need a finite number > 0, got {self.scale}")
        self._q_axes = tuple(matrix_to_quat(self.axes).tolist())
        self.p0 = np.zeros(3)
        self._set_zero_turn(np.array([1.0, 0.0, 0.0, 0.0]))

    def _set_zero_turn(self, q0: NDArray[np.float64]) -> None:
        # R = A R_dev R0^T A^T as quaternions: q_A * q_dev * q_right, q_right the turn (A R0)^T.
        self.q0 = q0
        self._right = tuple(matrix_to_quat((self.axes @ quat_to_matrix(q0)).T).tolist())

    def zero_here(self, position_cm: ArrayLike, euler_deg: ArrayLike) -> None:
        """Make this device pose map to ``offset`` with the identity orientation.

        Raises
        ------
        CalibrationError
            If the pose is not finite (nothing is changed).
        """
        pose = _finite_pose(position_cm, euler_deg)
        if pose is None:
            raise CalibrationError(
                f"zero here: need a finite pose of 3 + 3 numbers, got {position_cm!s} cm, {euler_deg!s} deg"
            )
        self.p0 = pose[0].copy()
        self._set_zero_turn(euler_to_quat(pose[1]))

    def pose(
        self, position_cm: ArrayLike, euler_deg: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """World pose of a device sample.

        Parameters
        ----------
        position_cm : array_like, shape (3,)
            Device frame, centimetres.
        euler_deg : array_like, shape (3,)
            Azimuth, elevation, roll, degrees.

        Returns
        -------
        (position, orientation) or None
            ``position`` shape (3,) in metres (world); ``orientation`` shape (4,), unit
            [w, x, y, z] with w >= 0. None if any input is not finite or has the wrong shape:
            a bad sample never becomes a pose.
        """
        pose = _finite_pose(position_cm, euler_deg)
        if pose is None:
            return None
        p, angles = pose[0], pose[1].tolist()
        position = self.offset + self.scale * 0.01 * (self.axes @ (p - self.p0))
        # Plain floats: this runs once per record, and numpy costs more than the arithmetic.
        q = quat_product_tuple(self._q_axes, euler_quat_tuple(*angles))
        q = quat_product_tuple(q, self._right)
        n = math.sqrt(sum(v * v for v in q)) * (1 if q[0] >= 0 else -1)  # unit, w >= 0
        return position, np.array(q) / n
