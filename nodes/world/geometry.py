"""Container geometry: convex polyhedra, exact volume below a plane, sections and clipping.

All lengths are metres, volumes cubic metres. A container's body frame has its origin at the
cavity's bottom centre and +y along its axis (DESIGN 3.1). Functions here are pure numpy and
shared by the liquid, colour and render nodes and the analysis: do not copy them elsewhere.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from liquidlab.nodes.world.rotation import rotation_from_tilt
from liquidlab.nodes.world.scene import ContainerSpec

# Relative tolerance (times the body's size) for "on the plane" and coplanar-face tests.
PLANE_EPS = 1e-12


class _Faces(tuple):
    """A tuple of index arrays (intp) that a Polyhedron has already converted: passed on (a
    transformed copy, a clip's kept body), it is not converted again, face by face."""


class HullError(ValueError):
    """A hull's vertices do not describe a convex cavity with a horizontal mouth."""


@dataclass(frozen=True)
class Polyhedron:
    """A convex polyhedron.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3), float64
        Vertex positions, metres.
    faces : tuple of ndarray of int
        Vertex indices per face, counter-clockwise seen from outside.
    mouth : int or None
        Index of the open top face in ``faces`` (None for a closed solid).
    cap : int or None
        For a clipped solid, the index of the cap face (the cutting plane); None otherwise.
    tris : ndarray, shape (T, 3), int
        Fan triangulation of every face (derived; shared by transformed copies).
    edges : ndarray, shape (E, 2), int
        Unique edges (derived).
    memo : dict
        Values derived from the vertices, computed once on first use (the vertices never change).
    shared : dict
        Values derived from the faces only, computed once on first use and shared, like
        ``tris`` and ``edges``, by the transformed copies.
    """

    vertices: np.ndarray
    faces: tuple
    mouth: int | None = None
    cap: int | None = None
    # tris, edges, shared: None only until __post_init__ derives them
    tris: np.ndarray = field(default=cast(np.ndarray, None), repr=False, compare=False)
    edges: np.ndarray = field(default=cast(np.ndarray, None), repr=False, compare=False)
    memo: dict = field(default_factory=dict, repr=False, compare=False)
    shared: dict = field(default=cast(dict, None), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.shared is None:
            object.__setattr__(self, "shared", {})
        object.__setattr__(self, "vertices", np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3))
        if type(self.faces) is not _Faces:
            object.__setattr__(self, "faces", _Faces(np.asarray(f, dtype=np.intp) for f in self.faces))
        if self.tris is None:
            tris = [(f[0], f[i], f[i + 1]) for f in self.faces for i in range(1, len(f) - 1)]
            object.__setattr__(self, "tris", np.array(tris, dtype=np.intp).reshape(-1, 3))
        if self.edges is None:
            e = (
                np.concatenate([np.stack([f, np.roll(f, -1)], 1) for f in self.faces])
                if self.faces
                else np.zeros((0, 2), np.intp)
            )
            object.__setattr__(self, "edges", np.unique(np.sort(e, axis=1), axis=0))


# --- building shapes -----------------------------------------------------------------------


def _ring(spec: ContainerSpec, radius: float, y: float) -> np.ndarray:
    """Polygon (sides, 3) at height y: angles 2 pi k / sides from body +X towards +Z."""
    if spec.shape == "box":
        w, d = spec.size[0] / 2, spec.size[1] / 2
        return np.array([[w, y, d], [-w, y, d], [-w, y, -d], [w, y, -d]], dtype=np.float64)
    a = 2 * np.pi * np.arange(spec.sides) / spec.sides
    return np.stack([radius * np.cos(a), np.full_like(a, y), radius * np.sin(a)], 1)


def _oriented(vertices: np.ndarray, faces: list) -> list:
    """Faces reversed where needed so that each is counter-clockwise seen from outside."""
    centre = vertices.mean(0)
    out = []
    for f in faces:
        p = vertices[f]
        starts, following = stacked([len(p)])
        n = newell(p, following, starts)[0]
        out.append(f if np.dot(n, p.mean(0) - centre) > 0 else f[::-1])
    return out


def cavity(spec: ContainerSpec) -> Polyhedron:
    """The cavity in the body frame; its mouth is the top face."""
    if spec.shape == "hull":
        verts, faces, mouth = hull_faces(spec.vertices)
        return Polyhedron(verts, tuple(faces), mouth)
    top_r = spec.top_radius if spec.shape == "frustum" else spec.radius
    bottom = _ring(spec, spec.radius, 0.0)
    top = _ring(spec, top_r, spec.height)
    k = len(bottom)
    verts = np.concatenate([bottom, top])
    idx = np.arange(k)
    sides = [np.array([i, (i + 1) % k, k + (i + 1) % k, k + i]) for i in idx]
    faces = _oriented(verts, [idx, idx + k] + sides)
    return Polyhedron(verts, tuple(faces), mouth=1)


def outer(spec: ContainerSpec) -> Polyhedron:
    """The outer solid: every cavity face but the mouth pushed out by ``spec.thickness``.

    The rim plane (the mouth's plane) is its top; it is a closed solid (``mouth`` None).
    """
    cav = cavity(spec)
    if spec.thickness == 0:
        return Polyhedron(cav.vertices, cav.faces, None)
    n, d = planes(cav)
    d = d + spec.thickness * (np.arange(len(d)) != cav.mouth)
    hs = HalfspaceIntersection(np.concatenate([n, -d[:, None]], 1), cav.vertices.mean(0))
    verts, faces, _ = _faces_of_points(hs.intersections)
    return Polyhedron(verts, tuple(faces), None)


def planes(poly: Polyhedron) -> tuple[np.ndarray, np.ndarray]:
    """Face planes: unit outward normals (F, 3) and offsets (F,), inside is n . x <= d."""
    if not poly.faces:
        return np.zeros((0, 3)), np.zeros(0)
    index, starts, sizes, following = _stacking(poly)
    corners = poly.vertices[index]
    n = newell(corners, following, starts)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("ij,ij->i", n, np.add.reduceat(corners, starts, axis=0) / sizes[:, None])


def face_centroids(poly: Polyhedron) -> np.ndarray:
    """The mean of each face's vertices (F, 3)."""
    if not poly.faces:
        return np.zeros((0, 3))
    index, starts, sizes, _ = _stacking(poly)
    return np.add.reduceat(poly.vertices[index], starts, axis=0) / sizes[:, None]


def newell(corners: np.ndarray, following: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Newell's vectors (F, 3), along each polygon's normal and twice its area long, of polygons
    stacked as the rows of ``corners`` (E, 3): ``following`` (E,) is each corner's successor
    in its polygon, ``starts`` (F,) each polygon's first row. Corners counter-clockwise seen
    from outside give outward normals. In differences and sums of corners, so a polygon far
    from the origin keeps its precision; one pass for all of them (a pose or level that moves
    makes every face's plane again, each frame)."""
    v, w = corners, corners[following]
    terms = np.column_stack(
        [
            (v[:, 1] - w[:, 1]) * (v[:, 2] + w[:, 2]),
            (v[:, 2] - w[:, 2]) * (v[:, 0] + w[:, 0]),
            (v[:, 0] - w[:, 0]) * (v[:, 1] + w[:, 1]),
        ]
    )
    return np.add.reduceat(terms, starts, axis=0)


def stacked(sizes) -> tuple[np.ndarray, np.ndarray]:
    """For polygons of ``sizes`` (F,) corners stacked in rows: each one's first row (F,) and
    each row's successor in its polygon (E,)."""
    sizes = np.asarray(sizes, dtype=np.intp)
    starts = np.cumsum(sizes) - sizes
    following = np.arange(1, int(sizes.sum()) + 1)
    following[starts + sizes - 1] = starts
    return starts, following


def _stacking(poly: Polyhedron) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A polyhedron's faces stacked (see :func:`newell`): the vertex index of every corner (E,),
    each face's first row and size (F,), each corner's successor (E,). From the faces alone, so
    kept in ``shared`` for the transformed copies."""
    if "stacking" not in poly.shared:
        sizes = np.array([len(f) for f in poly.faces], dtype=np.intp)
        starts, following = stacked(sizes)
        poly.shared["stacking"] = np.concatenate(poly.faces), starts, sizes, following
    return poly.shared["stacking"]


def hull_faces(points: Sequence[Sequence[float]]) -> tuple[np.ndarray, list, int]:
    """Polygon faces of a convex point set whose top (greatest y) vertices form the mouth.

    Returns
    -------
    vertices : ndarray (V, 3)
    faces : list of index arrays, counter-clockwise from outside
    mouth : int, index of the horizontal top face

    Raises
    ------
    HullError
        Fewer than 4 points, a flat set, a point that is not a hull vertex (not convex), or
        top vertices that do not make a horizontal face.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 4:
        raise HullError(f"needs at least 4 vertices, got {len(pts)}")
    verts, faces, hull = _faces_of_points(pts, check=True)
    scale = np.ptp(verts, axis=0).max()
    top = np.flatnonzero(verts[:, 1] >= verts[:, 1].max() - 1e-9 * scale)
    n, _ = planes(Polyhedron(verts, tuple(faces)))
    mouth = [i for i, f in enumerate(faces) if n[i, 1] > 1 - 1e-9 and set(f) == set(top)]
    if not mouth:
        raise HullError(
            f"the {len(top)} vertices of greatest y do not form a horizontal top "
            "face (the mouth): need at least 3 at the same greatest y"
        )
    return verts, faces, mouth[0]


def _faces_of_points(pts: np.ndarray, check: bool = False):
    """Merge a convex hull's triangles into polygon faces; optionally check convex position."""
    try:
        hull = ConvexHull(pts)
    except QhullError:
        raise HullError("the vertices are flat or degenerate (no volume)") from None
    scale = np.ptp(pts, axis=0).max()
    if check:
        inner = sorted(set(range(len(pts))) - set(hull.vertices))
        if inner:
            raise HullError(
                f"vertex {inner[0]} {pts[inner[0]].tolist()} is not on the convex "
                "hull: the cavity must be convex (no dents, no points inside)"
            )
    keep = np.asarray(hull.vertices)
    remap = -np.ones(len(pts), dtype=np.intp)
    remap[keep] = np.arange(len(keep))
    verts = pts[keep]
    groups: list[tuple[np.ndarray, float, set]] = []
    for simplex, eq in zip(hull.simplices, hull.equations):
        for nrm, off, members in groups:
            if np.dot(nrm, eq[:3]) > 1 - 1e-9 and abs(off - eq[3]) < 1e-9 * scale:
                members.update(simplex)
                break
        else:
            groups.append((eq[:3], eq[3], set(simplex)))
    faces = []
    for nrm, _, members in groups:
        idx = remap[sorted(members)]
        idx = idx[idx >= 0]
        faces.append(_sort_ccw(verts, idx, nrm))
    return verts, faces, hull


def _sort_ccw(verts: np.ndarray, idx: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Indices of a convex planar polygon sorted counter-clockwise seen from the normal's tip.

    verts (V, 3) m, idx (K,) int, normal (3,). The angles are about the vertices' mean, from
    the first vertex. (The mean, norm and cross product are written out: the same arithmetic
    as p.mean(0), np.linalg.norm and np.cross, without their overhead, which at these sizes is
    most of the cost of a clip's cap; the clip's tests hold it bit for bit to those.)
    """
    p = verts[idx]
    w = p - p.sum(0) / len(p)
    u = w[0]
    u = u / math.sqrt(u.dot(u))
    (n0, n1, n2), (u0, u1, u2) = normal.tolist(), u.tolist()
    v = np.array([n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0])
    ang = np.arctan2(w @ v, w @ u)
    return idx[ang.argsort()]


def enclosing_sphere(spec: ContainerSpec) -> tuple[np.ndarray, float]:
    """C and r: the centre (3,) (body frame) and radius of the cavity's enclosing sphere.

    For prisms, frustums and boxes this is the smallest sphere through the two rings, on the
    axis; for a hull, the sphere about the centre of its bounding box.
    """
    verts = cavity(spec).vertices
    if spec.shape == "hull":
        c = 0.5 * (verts.min(0) + verts.max(0))
    else:
        rb = np.linalg.norm(verts[0, [0, 2]])
        rt = np.linalg.norm(verts[-1, [0, 2]])
        h = spec.height
        c = np.array([0.0, float(np.clip((h * h + rt * rt - rb * rb) / (2 * h), 0, h)), 0.0])
    return c, float(np.linalg.norm(verts - c, axis=1).max())


def transformed(poly: Polyhedron, rotation: np.ndarray, translation: np.ndarray) -> Polyhedron:
    """The polyhedron moved to the world frame: x_world = rotation @ x + translation."""
    v = poly.vertices @ np.asarray(rotation, dtype=np.float64).T + np.asarray(translation, np.float64)
    return Polyhedron(v, poly.faces, poly.mouth, poly.cap, poly.tris, poly.edges, shared=poly.shared)


# --- volume, area and sections below a horizontal plane -----------------------------------


def volume_area_below(poly: Polyhedron, y: float) -> tuple[float, float]:
    """Volume of poly ∩ {Y <= y} (m^3) and the cross-section area at Y = y (m^2), exactly.

    The last result per solid is kept for its height (compared bit for bit, so -0.0 is not
    0.0): a level solve ends with an evaluation at the level it returns, and what follows asks
    for the same one again (a dipped container's displaced volume at its host's level, the
    next tick's start at an unchanged level), about half of all the calls in the lab's demo.
    """
    key = float(y).hex()
    kept = poly.memo.get("below")
    if kept is None or kept[0] != key:
        kept = poly.memo["below"] = (key, _volume_area_below(poly, y))
    return kept[1]


def volume_profile(poly: Polyhedron) -> VolumeProfile:
    """``volume_area_below(poly, .)`` as exact piecewise polynomials (``VolumeProfile``), for a
    solid asked at many heights (a fixed guest in a host, for every level its host takes).
    Between two vertex heights a convex polyhedron's section is a polygon whose corners move
    linearly in y, so its area is a quadratic that three sections fix, and the volume is its
    integral. Made once and kept with the solid.
    """
    if "profile" not in poly.memo:
        ys = np.unique(poly.vertices[:, 1]).tolist() if len(poly.tris) else [0.0]
        pieces = []  # per interval from ys[i]: the area's (q2, q1, q0) in s = y - ys[i], the volume at ys[i]
        total = 0.0
        for a, b in zip(ys[:-1], ys[1:]):
            s = np.array([0.25, 0.5, 0.75]) * (b - a)
            q2, q1, q0 = np.polyfit(s, [_volume_area_below(poly, a + t)[1] for t in s], 2).tolist()
            pieces.append((q2, q1, q0, total))
            total += ((q2 / 3 * (b - a) + q1 / 2) * (b - a) + q0) * (b - a)
        poly.memo["profile"] = VolumeProfile(ys, pieces, total)
    return poly.memo["profile"]


@dataclass(frozen=True)
class VolumeProfile:
    """y -> (volume below y m^3, section area m^2) of a solid, from its pieces between its vertex
    heights ``ys`` (m): (q2, q1, q0) of the area in s = y - ys[i] and the volume at ys[i], and
    its ``total`` volume. Evaluated in Python floats (a call of scipy's PPoly costs more than
    the clipping it replaces)."""

    ys: list[float]
    pieces: list[tuple[float, float, float, float]]
    total: float

    def __call__(self, y: float) -> tuple[float, float]:
        ys = self.ys
        if y <= ys[0] or not self.pieces:
            return 0.0, 0.0
        if y >= ys[-1]:
            return self.total, 0.0
        i = bisect.bisect_right(ys, y) - 1
        q2, q1, q0, v0 = self.pieces[i]
        s = y - ys[i]
        return v0 + ((q2 / 3 * s + q1 / 2) * s + q0) * s, (q2 * s + q1) * s + q0


def _volume_area_below(poly: Polyhedron, y: float) -> tuple[float, float]:
    """``volume_area_below`` computed: nothing kept but the clip patterns.

    Each triangle is clipped to Y <= y and the signed tetrahedra about a point r on the plane
    are summed (divergence theorem); with r on the plane the cap adds no volume, so it is never
    built. The cap's area is minus the y-part of the clipped triangles' area vectors, because
    the area vectors of a closed surface sum to zero.
    """
    tris = poly.tris
    if len(tris) == 0:
        return 0.0, 0.0
    V = poly.vertices
    # r must lie on the plane only when the plane cuts the solid (then the cap adds nothing);
    # keeping it within the solid's height range avoids cancellation for far-away planes.
    if "centre_xz_range_y" not in poly.memo:  # once per pose, not once per evaluation
        ys = V[:, 1]
        poly.memo["centre_xz_range_y"] = (V[:, 0].mean(), V[:, 2].mean(), ys.min(), ys.max())
    x, z, lo, hi = poly.memo["centre_xz_range_y"]
    r = np.array([x, min(max(y, lo), hi), z])
    idx, cuts = _clipped_triangles(tris, V, y, poly.shared.setdefault("clip", {}))
    if len(idx) == 0:
        return 0.0, 0.0
    T = (np.concatenate([V, cuts])[idx] if len(cuts) else V[idx]) - r
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    # (b x c) written out: np.cross costs more than the rest of the clip at these sizes.
    bxc_x = b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1]
    bxc_y = b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2]
    bxc_z = b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]
    vol = (a[:, 0] @ bxc_x + a[:, 1] @ bxc_y + a[:, 2] @ bxc_z) / 6.0
    # y-part of (b - a) x (c - a) = bxc_y + (c x a)_y + (a x b)_y
    cross_y = bxc_y + (c[:, 2] * a[:, 0] - c[:, 0] * a[:, 2]) + (a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2])
    area = -0.5 * cross_y.sum()
    return float(vol), float(area)


# A triangle's vertices below the plane as bits (1, 2, 4 for its vertices 0, 1, 2) index these:
# how many are below; the vertex to start from so that the below ones come first (with one
# below, that one; with two, the one after the vertex above); and the order of the pieces
# (all below, then one below, then two below; none below last, dropped).
_BITS = np.array([1, 2, 4])
_COUNT = np.array([0, 1, 1, 2, 1, 2, 2, 3])
_START = np.array([0, 0, 1, 0, 2, 2, 1, 0])
_GROUP = np.array([3, 1, 1, 2, 1, 2, 2, 0])
_ROT = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])


# Clip patterns kept per surface (which vertices are below -> pieces); a surface has few that
# occur, but an unbounded run of poses could meet many: the memo starts afresh past this many.
CLIP_MEMO_LIMIT = 512


def _clipped_triangles(
    tris: np.ndarray, V: np.ndarray, y: float, memo: dict | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The triangles (T, 3) of a surface with vertices V (N, 3) clipped to Y <= y.

    Returns ``idx`` (K, 3), the pieces' vertex indices into the rows of V stacked on ``cuts``
    (C, 3), and ``cuts``, the points (m) where edges cross the plane. The pieces depend only on
    which vertices are below the plane: ``memo`` (a dict kept with ``tris``) keeps them per
    such pattern, so a level solve, whose plane moves between the same vertices, builds them
    once; only the cut points are computed each time.
    """
    below = V[:, 1] <= y
    if memo is None:
        idx, p, q = _clip_pattern(tris, below, len(V))
    else:
        key = below.tobytes()
        kept = memo.get(key)
        if kept is None:
            if len(memo) >= CLIP_MEMO_LIMIT:
                memo.clear()
            kept = memo[key] = _clip_pattern(tris, below, len(V))
        idx, p, q = kept
    return idx, _cut(V[p], V[q], y)


def _clip_pattern(tris: np.ndarray, below: np.ndarray, n: int):
    """The pieces of triangles ``tris`` (T, 3) clipped to the side where ``below`` (n,) holds.

    Returns ``idx`` (K, 3) as ``_clipped_triangles`` does (cut points numbered from n on) and
    the end points p, q (C,) (p below) of the edges cut, in the order of the cut points. A
    triangle with one vertex a below gives (a, ab, ac); one with a, b below gives (a, b, bc) and
    (a, bc, ac); pieces are ordered by that case, and by triangle within it. All is done on
    index arrays; the arrays returned are read-only (they are kept).
    """
    code = below[tris] @ _BITS
    order = np.argsort(_GROUP[code], kind="stable")
    counts = np.bincount(_COUNT[code], minlength=4)
    keep = order[: len(order) - counts[0]]
    rolled = tris[keep[:, None], _ROT[_START[code[keep]]]]
    full, one, two = counts[3], counts[1], counts[2]
    part = rolled[full:]  # one below first, then two below
    # the first cut: ab for one below, bc for two below; the second: ac for both
    p = np.concatenate([part[:one, 0], part[one:, 1], part[:, 0]])
    q = np.concatenate([part[:one, 1], part[one:, 2], part[:, 2]])
    first = n + np.arange(one + two)
    second = first + one + two
    idx = np.empty((full + one + 2 * two, 3), np.intp)
    idx[:full] = rolled[:full]
    k = full + one
    idx[full:k, 0], idx[full:k, 1], idx[full:k, 2] = part[:one, 0], first[:one], second[:one]
    j = k + two
    idx[k:j, 0], idx[k:j, 1], idx[k:j, 2] = part[one:, 0], part[one:, 1], first[one:]
    idx[j:, 0], idx[j:, 1], idx[j:, 2] = part[one:, 0], first[one:], second[one:]
    for a in (idx, p, q):
        a.flags.writeable = False
    return idx, p, q


def _cut(p: np.ndarray, q: np.ndarray, y: float) -> np.ndarray:
    """Points (n, 3) where segments p-q (p below, q above Y = y) cross the plane."""
    t = (y - p[:, 1]) / (q[:, 1] - p[:, 1])
    out = p + t[:, None] * (q - p)
    out[:, 1] = y
    return out


def volume_below(poly: Polyhedron, y: float) -> float:
    """Volume (m^3) of poly ∩ {Y <= y}, exact (clip + signed tetrahedra)."""
    return volume_area_below(poly, y)[0]


def area_at(poly: Polyhedron, y: float) -> float:
    """Cross-section area (m^2) at the plane Y = y (the bottom face's area exactly at it)."""
    return volume_area_below(poly, y)[1]


def clamp_into(polygon: np.ndarray, points: np.ndarray, inset: float = 5e-4) -> np.ndarray:
    """Points (N, 2) moved into a convex polygon (K, 2) of either orientation, in (x, z) metres.

    Points inside stay; points outside go to the nearest boundary point, then `inset` metres
    towards the polygon's centroid, so that they are inside for any later test.
    """
    pts = np.array(points, dtype=np.float64)
    if len(polygon) < 3 or not len(pts):
        return pts
    a, b = polygon, np.roll(polygon, -1, axis=0)
    ab = b - a  # (K, 2)
    rel = pts[:, None, :] - a[None, :, :]  # (N, K, 2)
    # a point is inside when it lies on the inner side of every edge (which side that is
    # depends on which way the polygon turns)
    cross = ab[None, :, 0] * rel[..., 1] - ab[None, :, 1] * rel[..., 0]
    outside = (cross > 1e-12).any(axis=1) if _ccw_sign(polygon) < 0 else (cross < -1e-12).any(axis=1)
    if not outside.any():
        return pts
    t = np.clip(np.einsum("nkj,kj->nk", rel, ab) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    near = a[None] + t[..., None] * ab[None]  # (N, K, 2)
    k = np.argmin(((near - pts[:, None, :]) ** 2).sum(-1), axis=1)
    best = near[np.arange(len(pts)), k]
    towards = polygon.mean(axis=0) - best
    length = np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300)
    moved = best + towards / length * np.minimum(inset, length)
    pts[outside] = moved[outside]
    return pts


def _ccw_sign(polygon: np.ndarray) -> float:
    """The sign of the polygon's signed area in (x, z) (shoelace)."""
    x, z = polygon[:, 0], polygon[:, 1]
    return float(np.sign(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1))))


def section(poly: Polyhedron, y: float) -> np.ndarray:
    """Cross-section polygon (K, 3) at Y = y, counter-clockwise seen from above; (0, 3) if empty."""
    return _cap_polygon(poly, np.array([0.0, 1.0, 0.0]), y)


def _cap_polygon(poly: Polyhedron, n: np.ndarray, d: float) -> np.ndarray:
    """The polygon where the plane n . x = d cuts the convex solid, ccw about n; (0, 3) if none."""
    V = poly.vertices
    if len(V) == 0:
        return np.zeros((0, 3))
    s = V @ n - d
    if "tol" not in poly.memo:  # once per pose, not once per section
        poly.memo["tol"] = PLANE_EPS * max(np.ptp(V, axis=0).max(), 1e-300)
    tol = poly.memo["tol"]
    # a vertex's side (below, on, above): the vertices on the plane and the edges whose ends
    # lie on opposite sides depend on that pattern and the edges only, so they are kept per
    # pattern with the edges (shared by the transformed copies): a level's sections at nearby
    # heights and poses find them
    above, under = s > tol, s < -tol
    memo = poly.shared.setdefault("cap", {})
    key = above.tobytes() + under.tobytes()
    kept = memo.get(key)
    if kept is None:
        if len(memo) >= CLIP_MEMO_LIMIT:
            memo.clear()
        kept = memo[key] = _crossing(poly.edges, above, under)
    on_idx, i, j = kept
    on = V[on_idx]
    s0, s1 = s[i], s[j]
    p, q = V[i], V[j]
    t = (s0 / (s0 - s1))[:, None]
    pts = np.concatenate([on, p + t * (q - p)])
    if len(pts) < 3:
        return np.zeros((0, 3))
    if len(on):  # crossings of distinct edges are distinct; vertices on the plane may repeat
        pts = _unique_rows(pts, tol)
        if len(pts) < 3:
            return np.zeros((0, 3))
    c = pts.sum(0) / len(pts)  # what pts.mean(0) computes, without its overhead
    w = pts - c
    # (norms and the cross product written out, the latter in Python floats: the same
    # arithmetic as np.linalg.norm and np.cross, without their overhead, which is most of the
    # cost at these sizes)
    u = w[np.argmax(np.sqrt((w * w).sum(1)))]
    u = u / np.sqrt(u.dot(u))
    (n0, n1, n2), (u0, u1, u2) = n.tolist(), u.tolist()
    v = np.array([n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0])
    ang = np.arctan2(w @ v, w @ u)
    return pts[np.argsort(ang)]


def _crossing(e: np.ndarray, above: np.ndarray, under: np.ndarray):
    """For vertices above / under a plane (bool (V,) each; neither: on it) and edges e (E, 2):
    the indices of the vertices on the plane and the ends i, j (C,) of the edges crossing it
    (read-only: they are kept)."""
    side = above.view(np.int8) - under.view(np.int8)  # -1 below, 0 on, 1 above
    cross = np.flatnonzero(side[e[:, 0]] * side[e[:, 1]] < 0)
    out = (np.flatnonzero(side == 0), e[cross, 0], e[cross, 1])
    for a in out:
        a.flags.writeable = False
    return out


def _unique_rows(pts: np.ndarray, tol: float) -> np.ndarray:
    """Points (K, 3) with near-duplicates (within about tol) removed, the first of each kept."""
    key = np.round(pts / (16 * tol))
    # a section has a few dozen points at most: comparing all pairs is cheaper than np.unique
    same = (key[:, None, :] == key[None, :, :]).all(-1)
    return pts[~np.triu(same, 1).any(0)]


# --- clipping by a plane, kept per vertex pattern ------------------------------------------

# Recipes kept per solid's faces (vertex pattern -> the clip's bookkeeping): a solid meets few
# patterns while it fills or moves a little, but an unbounded run of poses could meet many, so
# the memo starts afresh past this many; likewise the bodies kept per recipe (by cap order).
CLIP_RECIPE_LIMIT = 256
CLIP_BODY_LIMIT = 16
_UP = np.array([0.0, 1.0, 0.0])
_UP.flags.writeable = False


@dataclass(frozen=True)
class ClipRecipe:
    """What ``clip_halfspace`` does for one vertex pattern, from the faces alone (no coordinates).

    A pattern gives each vertex's side of the plane, with the clip's tolerance: below, on,
    above (or NaN, which the clip neither keeps nor cuts). ``kind`` is "cut", or "whole"
    (nothing above: the clip is the solid itself) or "empty" (nothing below); the other
    attributes matter for "cut" only.

    Attributes
    ----------
    cut_ij : ndarray, shape (2C,), int
        The edges (i, j) cut, in the order the clip first meets them, as the C i's then the C
        j's (one gather for both ends): cut point k, numbered V + k after the solid's V
        vertices, is interpolated from vertex i[k] towards j[k].
    used : ndarray, shape (U,), int
        The rows of [vertices; cut points] the result keeps, ascending: its vertices.
    faces : tuple of ndarray of int
        The surviving faces, in order, as indices into the result's vertices.
    mouth : int or None
        The mouth's index in ``faces`` when it survives.
    cap : ndarray, shape (K,), int
        The cap's vertices (result numbering), ascending, not yet counter-clockwise (that
        order depends on the coordinates); fewer than 3: no cap.
    bodies : dict
        Per cap order (its bytes; None without a cap): the result's faces, tris and edges,
        derived once (a filling cup keeps one).
    """

    kind: str
    cut_ij: np.ndarray | None = None
    used: np.ndarray | None = None
    faces: tuple = ()
    mouth: int | None = None
    cap: np.ndarray | None = None
    bodies: dict = field(default_factory=dict, repr=False, compare=False)


_WHOLE, _EMPTY = ClipRecipe("whole"), ClipRecipe("empty")


def clip_recipe(faces: tuple, mouth: int | None, le: np.ndarray, ge: np.ndarray) -> ClipRecipe:
    """The clip's bookkeeping for a vertex pattern: ``le`` (V,) bool is s <= tol and ``ge``
    (V,) bool is s >= -tol, s being each vertex's signed distance (m) to the plane.

    Follows the clip's loop face by face (``_clipped_face``); a face left with fewer than 3
    distinct vertices is gone.
    """
    if le.all():
        return _WHOLE
    if ge.all():
        return _EMPTY
    sides = (le.tolist(), (le & ~ge).tolist(), (ge & ~le).tolist())
    cuts: dict[tuple[int, int], tuple[int, int, int]] = {}
    kept: list[list] = []
    new_mouth = None
    for fi, f in enumerate(faces):
        out = _clipped_face(f.tolist(), sides, cuts)
        if len(set(out)) >= 3:
            if fi == mouth:
                new_mouth = len(kept)
            kept.append(out)
    return _renumbered(kept, new_mouth, list(cuts.values()), sides[1])


def _clipped_face(f: list, sides: tuple, cuts: dict) -> list:
    """One face (vertex indices, ccw) clipped: a vertex not above is kept, an edge whose ends
    lie strictly on either side gets a cut point, numbered after the V vertices in the order
    first met (``cuts``: edge (min, max) -> (number, i, j), interpolated from i towards j, a
    dict so that the face across the edge finds it); repeats in a row are dropped."""
    keep, under, above = sides
    n, out = len(keep), []
    for k, i in enumerate(f):
        j = f[k + 1 - len(f)]
        if keep[i]:
            out.append(i)
        if (under[i] and above[j]) or (above[i] and under[j]):
            edge = (i, j) if i < j else (j, i)
            if edge not in cuts:
                cuts[edge] = (n + len(cuts), i, j)
            out.append(cuts[edge][0])
    return [v for k, v in enumerate(out) if v != out[k - 1]]


def _renumbered(kept: list, mouth: int | None, cuts: list, under: list) -> ClipRecipe:
    """The recipe from the surviving faces (indices into [vertices; cut points]) and the cuts
    (number, i, j) in order: the vertices used, renumbered ascending, and the cap's (on the
    plane: a kept vertex not under it, or a cut point)."""
    n = len(under)
    in_faces = {v for f in kept for v in f}
    on_plane = sorted({v for v in in_faces if v >= n or not under[v]} | {c[0] for c in cuts})
    used = sorted(in_faces | set(on_plane))
    remap = np.full(n + len(cuts), -1, dtype=np.intp)
    remap[used] = np.arange(len(used))
    cut_ij = [c[1] for c in cuts] + [c[2] for c in cuts]
    return ClipRecipe(
        "cut",
        _frozen(np.array(cut_ij, dtype=np.intp)),
        _frozen(np.array(used, dtype=np.intp)),
        tuple(_frozen(remap[np.array(f, dtype=np.intp)]) for f in kept),
        mouth,
        _frozen(remap[on_plane]),
    )


def _frozen(a: np.ndarray) -> np.ndarray:
    """a made read-only: it is kept, and shared by every clip that finds its recipe."""
    a.flags.writeable = False
    return a


def _recipes(poly: Polyhedron) -> dict:
    """The recipes kept for poly's faces and mouth (shared by its transformed copies)."""
    return poly.shared.setdefault(("clip recipes", poly.mouth), {})


def _tolerance(poly: Polyhedron) -> float:
    """The clip's and the sections' "on the plane" distance (m) for poly, kept with its vertices."""
    tol = poly.memo.get("tol")
    if tol is None:
        V = poly.vertices
        tol = poly.memo["tol"] = PLANE_EPS * max(np.ptp(V, axis=0).max() if len(V) else 0.0, 1e-300)
    return tol


def _top_face(poly: Polyhedron, n: np.ndarray) -> int | None:
    """The face that bounds poly along n (3,): its mouth, or else its face whose outward normal
    is n, if it has one (kept per direction with the vertices)."""
    if poly.mouth is not None:
        return poly.mouth
    key = ("top face", n.tobytes())
    if key not in poly.memo:
        normals = planes(poly)[0] if len(poly.faces) else np.zeros((0, 3))
        along = np.flatnonzero(normals @ (n / np.linalg.norm(n)) > 1.0 - 1e-9)
        poly.memo[key] = int(along[0]) if len(along) else None
    return poly.memo[key]


def clip_halfspace(poly: Polyhedron, normal: Sequence[float] | np.ndarray, offset: float) -> Polyhedron:
    """The closed solid poly ∩ {normal . x <= offset}; its last face is the cap when cut.

    ``cap`` is the index of the liquid's surface: the cap face when the plane cuts the solid;
    when the plane lies at or beyond the whole solid, the solid's face that bounds it along
    the normal (a cavity's mouth: a brim-full container's surface), if it has one. The mouth
    index follows the mouth face when it survives. An empty result (the plane at or below the
    solid's bottom) has no vertices. ``normal`` (3,) need not be
    a unit vector; ``offset`` is in metres times its length. The bookkeeping (which faces
    survive, which edges are cut) is kept per vertex pattern (``clip_recipe``); each call
    computes the cut points, the cap's counter-clockwise order and the result.
    """
    n = np.asarray(normal, dtype=np.float64)
    recipe, verts = _clipped(poly, n, offset)
    if recipe.kind == "whole":
        top = _top_face(poly, n)
        if top == poly.cap:
            return poly
        return Polyhedron(poly.vertices, poly.faces, poly.mouth, top, poly.tris, poly.edges, shared=poly.shared)
    if recipe.kind == "empty":
        return Polyhedron(np.zeros((0, 3)), (), None)
    cap = recipe.cap
    assert cap is not None and verts is not None  # a cut recipe has its cap and vertices
    order = _sort_ccw(verts, cap, n) if len(cap) >= 3 else None
    faces, tris, edges = _body(recipe, order)
    return Polyhedron(verts, faces, recipe.mouth, None if order is None else len(faces) - 1, tris, edges)


def side_faces_below(poly: Polyhedron, y: float) -> list[np.ndarray] | None:
    """The side faces (k, 3) (m) of ``clip_below(poly, y)``: every face but the cap and the
    mouth, in its order; None when that body has fewer than two faces.

    What the colour's side buffer needs, without the cap's counter-clockwise order (a third of
    a clip's cost while a cup fills) or a Polyhedron.
    """
    recipe, verts = _clipped(poly, _UP, y)
    if recipe.kind == "empty":
        return None
    if recipe.kind == "whole":
        verts, faces, count = poly.vertices, poly.faces, len(poly.faces)
        skip: tuple[int | None, ...] = (_top_face(poly, _UP), poly.mouth)
    else:
        assert recipe.cap is not None and verts is not None  # a cut recipe has its cap and vertices
        faces, skip, count = recipe.faces, (recipe.mouth,), len(recipe.faces) + (len(recipe.cap) >= 3)
    if count < 2:
        return None
    return [verts[f] for k, f in enumerate(faces) if k not in skip]


def _clipped(poly: Polyhedron, n: np.ndarray, offset: float) -> tuple[ClipRecipe, np.ndarray | None]:
    """The recipe of poly's pattern for the plane n . x = offset, and the result's vertices
    (U, 3) (m): poly's that are kept and the cut points (None for the trivial recipes)."""
    V = poly.vertices
    s = V @ n - offset
    tol = _tolerance(poly)
    le, ge = s <= tol, s >= -tol
    memo = _recipes(poly)
    key = le.tobytes() + ge.tobytes()
    recipe = memo.get(key)
    if recipe is None:
        if len(memo) >= CLIP_RECIPE_LIMIT:
            memo.clear()
        recipe = memo[key] = clip_recipe(poly.faces, poly.mouth, le, ge)
    if recipe.kind != "cut":
        return recipe, None
    assert recipe.cut_ij is not None and recipe.used is not None  # a cut recipe has both
    c = len(recipe.cut_ij) // 2
    if not c:
        return recipe, V[recipe.used]
    # both ends of every cut edge gathered at once (i's then j's), then split
    sij, Vij = s[recipe.cut_ij], V[recipe.cut_ij]
    si, Vi = sij[:c], Vij[:c]
    t = si / (si - sij[c:])
    return recipe, np.concatenate([V, Vi + t[:, None] * (Vij[c:] - Vi)])[recipe.used]


def _body(recipe: ClipRecipe, order: np.ndarray | None) -> tuple[tuple, np.ndarray, np.ndarray]:
    """The result's faces (the recipe's, then the cap in ``order``), tris and edges, kept per
    cap order: ``Polyhedron`` derives the tris and edges from the faces once, not per call."""
    key = None if order is None else order.tobytes()
    kept = recipe.bodies.get(key)
    if kept is None:
        if len(recipe.bodies) >= CLIP_BODY_LIMIT:
            recipe.bodies.clear()
        faces = recipe.faces if order is None else recipe.faces + (_frozen(order.copy()),)
        derived = Polyhedron(np.zeros((0, 3)), faces)
        kept = recipe.bodies[key] = (derived.faces, _frozen(derived.tris), _frozen(derived.edges))
    return kept


def clip_below(poly: Polyhedron, y: float) -> Polyhedron:
    """The closed solid poly ∩ {Y <= y}; its last face is the cap (the liquid surface)."""
    return clip_halfspace(poly, _UP, y)


def intersect(a: Polyhedron, b: Polyhedron, b_planes: tuple[np.ndarray, np.ndarray] | None = None) -> Polyhedron:
    """The convex solid a ∩ b (every face plane of b clips a).

    ``b_planes`` is ``planes(b)`` (normals (F, 3), offsets (F,) m) where the caller keeps them
    (a container's world planes): computing them again costs more than the clipping.
    """
    n, d = planes(b) if b_planes is None else b_planes
    out = a
    for ni, di in zip(n, d):
        out = clip_halfspace(out, ni, di)
        if len(out.vertices) == 0:
            break
    # the triangulation and edges depend on the faces only: pass them on, do not rebuild them
    return Polyhedron(out.vertices, out.faces, None, None, out.tris, out.edges)


# --- outflow and capacity ------------------------------------------------------------------


def outflow_point(poly: Polyhedron) -> np.ndarray:
    """F (3,): the lowest vertex of the mouth polygon in world y (the first one on a tie)."""
    assert poly.mouth is not None  # called with a cavity, which has a mouth
    m = poly.faces[poly.mouth]
    return poly.vertices[m[np.argmin(poly.vertices[m, 1])]].copy()


def capacity(poly: Polyhedron) -> float:
    """V_m = v(F_y): the most the cavity holds at its current pose (m^3)."""
    return volume_below(poly, outflow_point(poly)[1])


def capacity_of(spec: ContainerSpec) -> float:
    """Capacity (m^3) of a container at its initial tilt (scene validation)."""
    R = rotation_from_tilt(*np.radians(spec.tilt_deg))
    return capacity(transformed(cavity(spec), R, np.zeros(3)))
