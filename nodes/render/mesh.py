"""Geometry the renderer derives from polyhedra and the view (pure numpy).

Faces are index arrays into a (V, 3) vertex array, counter-clockwise seen from outside, as in
`liquidlab.nodes.world.geometry.Polyhedron`; all positions are world metres.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from liquidlab.nodes.world.geometry import Polyhedron

Faces = Sequence[np.ndarray]


def view_cosines(normals: np.ndarray, centroids: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """cos theta_i between each face's normal and e_i, the eye-to-centroid vector, shape (F,).

    A face turned towards the eye has cos < 0 (its outward normal points back at the eye):
    that is a front face; cos >= 0 is a back face (seed 3.2.2).
    """
    e = centroids - eye
    e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
    return np.einsum("ij,ij->i", normals, e)


def opacity(cos: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Glass opacity 1 - T_i with T_i = |cos theta_i| (seed eq. 3.2), scaled into [lo, hi]."""
    return lo + (1.0 - np.abs(cos)) * (hi - lo)


def fan(poly: Polyhedron, order: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The triangles of the faces listed in `order`, from the polyhedron's own fans.

    `Polyhedron.tris` holds len(face) - 2 triangles per face, face after face.

    Returns
    -------
    positions : ndarray, shape (3T, 3)
        Triangle corners, three per triangle, faces in the given order.
    face_of : ndarray, shape (3T,)
        The index of the face each corner belongs to.
    """
    order = np.asarray(order, dtype=int).reshape(-1)
    counts = np.array([len(f) - 2 for f in poly.faces], dtype=int)
    starts = np.cumsum(counts) - counts
    if not len(order):
        return np.zeros((0, 3)), np.zeros(0, int)
    rows = np.concatenate([np.arange(starts[k], starts[k] + counts[k]) for k in order])
    return poly.vertices[poly.tris[rows].ravel()], np.repeat(order, 3 * counts[order])


def fragment_uv(
    points: np.ndarray, rows: np.ndarray, axis: np.ndarray, top_y: float, buffer_width: float, buffer_height: float
) -> np.ndarray:
    """DCS buffer coordinates of points on the liquid's front side faces, shape (N, 2).

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        World positions (m).
    rows : ndarray, shape (N, 5)
        For each point, its face's fragment: (face, w0, w1, u0, u1) as the colour node's
        `side.fragments` lays them out (seed eq. 3.7): the face spans [w0, w1] along the WS
        `axis` and gets [u0, u1] (m) of the buffer.
    top_y : float
        The level (m): v = 0 there, growing downwards.
    buffer_width, buffer_height : float
        The buffer's size (m): columns and rows times the spacing.

    Returns
    -------
    ndarray, shape (N, 2)
        (u, v) in [0, 1] over the texture: u linear in the WS coordinate across each face.
    """
    _, w0, w1, u0, u1 = rows.T
    span = w1 - w0
    t = np.clip((points @ axis - w0) / np.where(span > 0.0, span, 1.0), 0.0, 1.0)
    u = (u0 + t * (u1 - u0)) / buffer_width
    return np.c_[u, (top_y - points[:, 1]) / buffer_height]


def half_planes(polygon: np.ndarray) -> np.ndarray:
    """Inside tests of a convex polygon's xz projection, shape (K, 3).

    Row k is (a, b, c) with a x + b z + c >= 0 inside edge k, whichever way the polygon winds;
    (a, b) is a unit vector, so a x + b z + c is the distance (m) inside that edge.
    """
    xz = polygon[:, [0, 2]]
    d = np.roll(xz, -1, axis=0) - xz
    ab = np.c_[-d[:, 1], d[:, 0]] / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    c = -np.einsum("ij,ij->i", ab, xz)
    sign = np.sign(ab @ xz.mean(axis=0) + c)
    sign[sign == 0] = 1.0
    return np.c_[ab, c] * sign[:, None]


def inside(planes: np.ndarray, xz: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Which points (..., 2) lie at least `margin` (m) inside the half-planes (K, 3); bool (...)."""
    return np.all(xz @ planes[:, :2].T + planes[:, 2] >= margin, axis=-1)


def grid_triangles(ny: int, nx: int) -> np.ndarray:
    """Triangle indices of a (ny, nx) node grid, row-major nodes, shape (2 (ny-1)(nx-1), 3)."""
    i = np.arange(ny * nx).reshape(ny, nx)
    a, b, c, d = i[:-1, :-1], i[:-1, 1:], i[1:, :-1], i[1:, 1:]
    return np.concatenate([np.stack([a, c, b], -1), np.stack([b, c, d], -1)]).reshape(-1, 3)


def far_to_near(points: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Indices that sort points (N, 3) by decreasing distance from the eye."""
    return np.argsort(-np.linalg.norm(np.asarray(points) - eye, axis=1), kind="stable")
