"""The DCS side buffer of one container (seed 3.3, DESIGN 4.2).

A vertical square buffer pi r x pi r of spacing d, ``layers`` deep (layer 0 faces the
viewer), in the vertical plane through C perpendicular to the view. Row 0 is its top row,
at the level; rows go down. Its horizontal coordinate u (m, 0 at the left edge) is tied to
the WS axis: a horizontal unit vector perpendicular to s = C - eye (+X when s is along +Z).
Each front-facing side face i of the liquid body covers [w0_i, w1_i] along WS (width
W_i = w1_i - w0_i) and gets the fragment of length L_i = W_i / sum(W) * pi r (seed eq.
3.7), fragments laid side by side in WS order.
"""

from __future__ import annotations

import math

import numpy as np

from liquidlab.messages import SideColour
from liquidlab.nodes.colour.field import ColourField
from liquidlab.nodes.world.geometry import newell, stacked


def ws_axis(centre: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """The WS axis (3,): horizontal, perpendicular to s = C - eye, equal to +X for s along +Z.

    It is y x s normalised, so looking straight down (s vertical) has no WS axis; +X is
    used then.
    """
    s = np.asarray(centre, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    axis = np.array([s[2], 0.0, -s[0]])
    norm = np.linalg.norm(axis)
    return axis / norm if norm > 1e-12 * max(float(np.linalg.norm(s)), 1e-300) else np.array([1.0, 0, 0])


def _stacked(faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertices of polygons (k_i, 3) stacked, shape (sum k_i, 3) float64, the index of
    each polygon's first vertex and its k_i, shape (F,) each: one numpy pass for all faces."""
    v = np.concatenate([np.asarray(f, dtype=np.float64).reshape(-1, 3) for f in faces])
    sizes = np.array([len(f) for f in faces])
    return v, np.cumsum(sizes) - sizes, sizes


def face_normals(faces) -> np.ndarray:
    """Unit normals (F, 3) of planar polygons (k, 3) by Newell's method
    (:func:`~liquidlab.nodes.world.geometry.newell`); a polygon with no area gets a zero
    normal."""
    if not len(faces) or not all(len(f) for f in faces):
        return np.array([_newell(f) for f in faces]).reshape(-1, 3)
    v, _, sizes = _stacked(faces)
    starts, following = stacked(sizes)
    n = newell(v, following, starts)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def _newell(face) -> np.ndarray:
    """Newell's normal (3,) of one polygon (k, 3), unit or zero (the reference form)."""
    v = np.asarray(face, dtype=np.float64).reshape(-1, 3)
    w = np.roll(v, -1, axis=0)
    n = np.array(
        [
            np.sum((v[:, 1] - w[:, 1]) * (v[:, 2] + w[:, 2])),
            np.sum((v[:, 2] - w[:, 2]) * (v[:, 0] + w[:, 0])),
            np.sum((v[:, 0] - w[:, 0]) * (v[:, 1] + w[:, 1])),
        ]
    )
    length = np.linalg.norm(n)
    return n / length if length > 0 else n


def front_facing(faces, normals: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Indices of the faces seen from the front: normal . (centroid - eye) < 0."""
    if not len(faces):
        return np.zeros(0, dtype=int)
    return _front(*_stacked(faces), np.asarray(normals, dtype=np.float64), eye)


def _front(v: np.ndarray, starts: np.ndarray, sizes: np.ndarray, normals: np.ndarray, eye) -> np.ndarray:
    """:func:`front_facing` of stacked faces (see :func:`_stacked`); normals (F, 3)."""
    centroids = np.add.reduceat(v, starts, axis=0) / sizes[:, None]
    facing = np.einsum("ij,ij->i", normals, centroids - eye)
    return np.flatnonzero(facing < 0)


def fragments(faces, normals: np.ndarray, eye: np.ndarray, axis: np.ndarray, length: float):
    """DCS buffer fragments of the front-facing faces (seed eq. 3.7).

    Parameters
    ----------
    faces : sequence of ndarray, shape (k, 3)
        The liquid body's side faces (every face but the surface), world coordinates (m).
    normals : ndarray, shape (F, 3)
        Their outward normals.
    eye : ndarray, shape (3,)
        The eye position (m).
    axis : ndarray, shape (3,)
        The WS axis (:func:`ws_axis`).
    length : float
        The buffer width pi r (m).

    Returns
    -------
    origin : float
        WS coordinate of the leftmost front-face vertex (m).
    width : float
        sum(W_i) over the front faces (m); 0 when no front face has a width.
    table : ndarray, shape (m, 5)
        One row per front face in WS order: face index, w0, w1 (its WS range, m), u0, u1
        (its fragment in the buffer, m; u1 - u0 = L_i, the u1 of one row is the u0 of
        the next, the last u1 is ``length``).
    """
    if not len(faces) or not all(len(f) for f in faces):
        return 0.0, 0.0, np.zeros((0, 5))
    v, starts, sizes = _stacked(faces)
    front = _front(v, starts, sizes, np.asarray(normals, dtype=np.float64), eye)
    if not front.size:
        return 0.0, 0.0, np.zeros((0, 5))
    w = v @ axis
    w0, w1 = np.minimum.reduceat(w, starts)[front], np.maximum.reduceat(w, starts)[front]
    order = np.lexsort((w1, w0))  # by w0, then w1; stable like sorted()
    table = np.column_stack([front[order], w0[order], w1[order]]).astype(np.float64)
    widths = table[:, 2] - table[:, 1]
    total = float(widths.sum())
    if total <= 0:
        return 0.0, 0.0, np.zeros((0, 5))
    ends = np.cumsum(widths / total * length)
    begins = np.concatenate([[0.0], ends[:-1]])
    return float(table[:, 1].min()), total, np.column_stack([table, begins, ends])


class SideBuffer:
    """Colour state and geometry of one container's DCS buffer.

    Parameters
    ----------
    radius : float
        r, the radius of the cavity's enclosing sphere (m); the buffer is pi r x pi r.
    spacing : float
        d (m).
    layers : int
        Layers going away from the viewer (layer 0 is shown).
    **field_options
        Passed to :class:`~liquidlab.nodes.colour.field.ColourField`.
    """

    def __init__(self, radius: float, spacing: float, layers: int, **field_options):
        self.length = math.pi * float(radius)
        self.spacing = float(spacing)
        self.n = max(1, math.ceil(self.length / self.spacing - 1e-9))
        self.field = ColourField((self.n, self.n), layers, books=False, **field_options)  # follows its surface
        self.axis = np.array([1.0, 0.0, 0.0])
        self.origin = 0.0
        self.width = 0.0
        self.top_y = 0.0
        self.table = np.zeros((0, 5))

    def fill(self, weight: float, colour) -> None:
        """Uniform state: the whole buffer active, P = weight / cells, Q = P * colour."""
        self.field.fill(np.ones((self.n, self.n), dtype=bool), weight, colour)

    def configure(self, centre, level_y: float, eye, faces, normals) -> bool:
        """Recompute the WS axis and the fragments; return whether any front face has width."""
        eye = np.asarray(eye, dtype=np.float64)
        self.axis = ws_axis(centre, eye)
        self.top_y = float(level_y)
        self.origin, self.width, self.table = fragments(faces, normals, eye, self.axis, self.length)
        return self.width > 0

    def column_of(self, point) -> int:
        """Buffer column where ``point`` (3,) projects on the WS axis, through its fragment.

        A point outside every front face's WS range goes to the nearest one.
        """
        return int(self.columns_of(np.asarray(point, dtype=np.float64)[None])[0])

    def columns_of(self, points: np.ndarray) -> np.ndarray:
        """:meth:`column_of` of many points (n, 3) at once, shape (n,) int."""
        if not len(self.table):
            return np.zeros(len(points), dtype=int)
        w = points[:, 0] * self.axis[0] + points[:, 2] * self.axis[2]  # the axis is horizontal
        _, w0, w1, u0, u1 = self.table.T
        # The first fragment whose face contains w, else the nearest.
        gap = np.maximum(w0 - w[:, None], 0.0) + np.maximum(w[:, None] - w1, 0.0)  # (n, m)
        k = np.argmin(gap, axis=1)
        w0, w1, u0, u1 = w0[k], w1[k], u0[k], u1[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(w1 > w0, np.minimum(np.maximum((w - w0) / (w1 - w0), 0.0), 1.0), 0.0)
        return np.minimum(np.maximum((u0 + t * (u1 - u0)) // self.spacing, 0), self.n - 1).astype(int)

    def deposit(self, point, weight: float, colour) -> None:
        """Add an inflow that landed at surface point ``point`` (3,): top row, front layer."""
        self.field.deposit((0, self.column_of(point)), weight, colour)

    def deposit_many(self, points: np.ndarray, weights: np.ndarray, colours: np.ndarray) -> None:
        """:meth:`deposit` of n inflows at once: points (n, 3), weights (n,), colours (n, 4)."""
        cells = np.column_stack([np.zeros(len(points), dtype=int), self.columns_of(points)])
        self.field.deposit_many(cells, weights, colours)

    def remove(self, weight: float, point=None, report: bool = True):
        """Remove ``weight`` (at the average colour, or near the top of ``point``'s column);
        see :meth:`~liquidlab.nodes.colour.field.ColourField.remove` for ``report``."""
        near = None if point is None else (0, self.column_of(point))
        return self.field.remove(weight, near, report)

    def state(self, rgba: np.ndarray | None = None) -> SideColour:
        """The buffer for the ``/colour/side`` topic: axis, origin, width, top_y, spacing,
        rgba (n, n, 4) float32 (row 0 at the level, column 0 at u = 0), fragments (m, 5).

        ``rgba``, if given, is this field's ``rgba(0)`` computed already (by the model)."""
        return SideColour(
            axis=self.axis.copy(),
            origin=self.origin,
            width=self.width,
            top_y=self.top_y,
            spacing=self.spacing,
            rgba=self.field.rgba(0) if rgba is None else rgba,
            fragments=self.table.copy(),
        )


def liquid_side_faces(body) -> tuple[list, np.ndarray]:
    """Side faces and outward normals of a liquid body for :meth:`ColourModel.set_side_faces`.

    Parameters
    ----------
    body : Polyhedron
        The liquid body in the world frame, as ``nodes/world/geometry.py``'s
        ``clip_below(cavity, level_y)`` gives it: its ``cap`` (the surface) and ``mouth``
        (if any) are left out; every other face, the bottom included, is a side face.

    Returns
    -------
    faces : list of ndarray, shape (k, 3)
    normals : ndarray, shape (F, 3)
    """
    skip = {body.cap, body.mouth}
    faces = [body.vertices[f] for k, f in enumerate(body.faces) if k not in skip]
    return faces, face_normals(faces)
