"""Polhemus attitude maths: Euler angles, rotation matrices and quaternions (pure numpy).

The Polhemus convention (isotrak2-protocol.md, section 7): azimuth about the reference Z axis,
then elevation about the new Y axis, then roll about the new X axis, so
R = Rz(azimuth) @ Ry(elevation) @ Rx(roll), whose columns are the receiver's axes in reference
coordinates (v_ref = R @ v_receiver). Quaternions are [w, x, y, z].
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def euler_to_matrix(euler_deg: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of Polhemus Euler angles.

    Parameters
    ----------
    euler_deg : array_like, shape (3,)
        Azimuth, elevation, roll in degrees.

    Returns
    -------
    ndarray, shape (3, 3)
        R = Rz(azimuth) @ Ry(elevation) @ Rx(roll).
    """
    a, e, r = np.radians(np.asarray(euler_deg, dtype=float))
    ca, sa, ce, se, cr, sr = np.cos(a), np.sin(a), np.cos(e), np.sin(e), np.cos(r), np.sin(r)
    return np.array(
        [
            [ca * ce, ca * se * sr - sa * cr, ca * se * cr + sa * sr],
            [sa * ce, ca * cr + sa * se * sr, sa * se * cr - ca * sr],
            [-se, ce * sr, ce * cr],
        ]
    )


def matrix_to_euler(matrix: ArrayLike) -> NDArray[np.float64]:
    """Polhemus Euler angles of a rotation matrix.

    Parameters
    ----------
    matrix : array_like, shape (3, 3)
        A rotation matrix.

    Returns
    -------
    ndarray, shape (3,)
        Azimuth in [-180, 180], elevation in [-90, 90], roll in [-180, 180], degrees. At
        elevation +-90 only azimuth - roll (or + roll) is defined; roll is then reported as 0.
    """
    m = np.asarray(matrix, dtype=float)
    elevation = np.arcsin(np.clip(-m[2, 0], -1.0, 1.0))
    if abs(m[2, 0]) > 1.0 - 1e-12:
        # Gimbal lock: fold the whole turn into azimuth so that R is still reproduced.
        azimuth = np.arctan2(-m[0, 1], m[1, 1])
        return np.degrees([azimuth, elevation, 0.0])
    return np.degrees([np.arctan2(m[1, 0], m[0, 0]), elevation, np.arctan2(m[2, 1], m[2, 2])])


def quat_to_matrix(quat: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a quaternion, normalised first (device quaternions may not be unit).

    Parameters
    ----------
    quat : array_like, shape (4,)
        [w, x, y, z], any non-zero length.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(matrix: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion of a rotation matrix (Shepperd's method: stable for every rotation).

    Parameters
    ----------
    matrix : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (4,)
        [w, x, y, z] with w >= 0.
    """
    m = np.asarray(matrix, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    # Build from the largest of w, x, y, z so the division is never by a small number.
    k = int(np.argmax([trace, m[0, 0], m[1, 1], m[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def euler_to_quat(euler_deg: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion of Polhemus Euler angles: q = qz(azimuth) * qy(elevation) * qx(roll).

    Parameters
    ----------
    euler_deg : array_like, shape (3,)
        Azimuth, elevation, roll in degrees.

    Returns
    -------
    ndarray, shape (4,)
        [w, x, y, z] with w >= 0.
    """
    q = euler_quat_tuple(*(float(v) for v in euler_deg))
    return np.array(q) if q[0] >= 0 else -np.array(q)


def quat_multiply(p: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product p * q of [w, x, y, z] quaternions (the turn q, then p), shape (4,)."""
    return np.array(quat_product_tuple(tuple(map(float, p)), tuple(map(float, q))))


def quat_conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """The inverse turn of a unit quaternion [w, x, y, z], shape (4,)."""
    w, x, y, z = (float(v) for v in q)
    return np.array([w, -x, -y, -z])


# Plain-float forms: they run once per tracker record, where numpy's per-call overhead on
# arrays of 3 or 4 numbers would cost more than the arithmetic.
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
    """``quat_multiply`` on tuples of floats."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def slerp(q0: ArrayLike, q1: ArrayLike, s: float) -> NDArray[np.float64]:
    """Spherical interpolation between unit quaternions, shape (4,), along the shorter arc.

    Parameters
    ----------
    q0, q1 : array_like, shape (4,)
        [w, x, y, z] unit quaternions.
    s : float
        0 gives q0, 1 gives q1.
    """
    a, b = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    dot = float(a @ b)
    if dot < 0.0:  # q and -q are the same turn; take the short way.
        b, dot = -b, -dot
    if dot > 1.0 - 1e-9:
        q = a + s * (b - a)
    else:
        theta = np.arccos(dot)
        q = (np.sin((1 - s) * theta) * a + np.sin(s * theta) * b) / np.sin(theta)
    return q / np.linalg.norm(q)
