"""Rotations, pure: matrices and [w, x, y, z] quaternions in the lab's two angle conventions.

- The seed's container tilt (phi, theta, psi), radians: R = Rz(theta) @ Rx(phi) @ Ry(psi),
  scipy's intrinsic "ZXY" with the angles in the order (theta, phi, psi).
- Polhemus Euler angles (azimuth, elevation, roll), degrees (isotrak2-protocol.md, section 7):
  R = Rz(azimuth) @ Ry(elevation) @ Rx(roll), intrinsic "ZYX"; its columns are the receiver's
  axes in reference coordinates (v_ref = R @ v_receiver).

At a gimbal lock (the middle angle at +-90 deg) only the sum or the difference of the outer
angles is defined: the last is reported as 0 and the first takes the whole turn. Quaternions
are [w, x, y, z] (DESIGN 2.3, scipy's ``scalar_first``); those returned have w >= 0.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

TILT, POLHEMUS = "ZXY", "ZYX"  # intrinsic axis sequences (upper case: intrinsic, in scipy)


def rotation_from_tilt(phi: float, theta: float, psi: float) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) of a container tilt in radians: Rz(theta) @ Rx(phi) @ Ry(psi)."""
    return Rotation.from_euler(TILT, [theta, phi, psi]).as_matrix()


def tilt_from_rotation(matrix: ArrayLike) -> NDArray[np.float64]:
    """(phi, theta, psi) (3,) in radians of a rotation matrix (3, 3); phi in [-pi/2, pi/2]."""
    theta, phi, psi = _angles(matrix, TILT, degrees=False)
    return np.array([phi, theta, psi])


def euler_to_matrix(euler_deg: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) of Polhemus angles (3,): azimuth, elevation, roll in degrees."""
    return Rotation.from_euler(POLHEMUS, euler_deg, degrees=True).as_matrix()


def matrix_to_euler(matrix: ArrayLike) -> NDArray[np.float64]:
    """Polhemus angles (3,) in degrees of a rotation matrix (3, 3): azimuth in [-180, 180],
    elevation in [-90, 90], roll in [-180, 180]."""
    return _angles(matrix, POLHEMUS, degrees=True)


def euler_to_quat(euler_deg: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (4,) [w, x, y, z], w >= 0, of Polhemus angles (3,) in degrees."""
    return Rotation.from_euler(POLHEMUS, euler_deg, degrees=True).as_quat(canonical=True, scalar_first=True)


def quat_to_matrix(quat: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) of a quaternion (4,) [w, x, y, z] of any non-zero length (device
    quaternions may not be unit): it is normalised first."""
    return Rotation.from_quat(quat, scalar_first=True).as_matrix()


def matrix_to_quat(matrix: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (4,) [w, x, y, z], w >= 0, of a rotation matrix (3, 3)."""
    return Rotation.from_matrix(matrix).as_quat(canonical=True, scalar_first=True)


def slerp(q0: ArrayLike, q1: ArrayLike, s: float) -> NDArray[np.float64]:
    """The turn a fraction ``s`` of the way from q0 (s = 0) to q1 (s = 1) along the shorter arc,
    at constant angular speed: a unit quaternion (4,) [w, x, y, z] on q0's side (q and -q are
    the same turn)."""
    r0 = Rotation.from_quat(q0, scalar_first=True)
    step = (r0.inv() * Rotation.from_quat(q1, scalar_first=True)).as_rotvec()  # angle <= pi: the short way
    q = (r0 * Rotation.from_rotvec(s * step)).as_quat(scalar_first=True)
    return q if q @ np.asarray(q0, dtype=float) >= 0 else -q


def _angles(matrix: ArrayLike, seq: str, degrees: bool) -> NDArray[np.float64]:
    # scipy warns at a gimbal lock, where its angles (the last one 0) still give the rotation
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_matrix(matrix).as_euler(seq, degrees=degrees)


# Plain-float forms: they run once per tracker record, where scipy's per-call overhead (about
# 20 us) on 3 or 4 numbers would cost forty times the arithmetic.
def euler_quat_tuple(azimuth: float, elevation: float, roll: float) -> tuple[float, ...]:
    """``euler_to_quat`` on floats (degrees), as a tuple (w, x, y, z), sign not normalised."""
    a, e, r = math.radians(azimuth) / 2, math.radians(elevation) / 2, math.radians(roll) / 2
    ca, sa, ce, se, cr, sr = math.cos(a), math.sin(a), math.cos(e), math.sin(e), math.cos(r), math.sin(r)
    return (
        ca * ce * cr + sa * se * sr,
        ca * ce * sr - sa * se * cr,
        ca * se * cr + sa * ce * sr,
        sa * ce * cr - ca * se * sr,
    )


def quat_product_tuple(p: tuple[float, ...], q: tuple[float, ...]) -> tuple[float, ...]:
    """Hamilton product p * q (the turn q, then p) of (w, x, y, z) tuples of floats."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )
