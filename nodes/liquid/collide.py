"""Swept collision of particle segments with every container at once (DESIGN 3.4).

A container is a convex set of face planes n . x <= d in its body frame: the cavity, and the
outer solid (the same planes but the mouth's pushed out by the wall thickness). A particle's
tick is the segment from its previous position, seen in the container's previous pose, to its
new one, seen in the current pose; in the body frame that motion is a straight line, so the
signed distance to a plane goes linearly from s0 to s1, and Cyrus-Beck clipping needs only
s0 and s1. A moving wall therefore cannot sweep past a particle either. All containers are
handled in one set of array operations: planes are padded to a common count.

Two cheap tests set aside the segments to which nothing can happen this tick. First the broad
phase: a segment wholly outside one face of a container's box (the outer solid's bounding box
in its body frame, six planes whatever its shape) never enters that outer solid, since each
box plane is a nonnegative sum of the solid's own (Farkas), and so it is outside one of those
at every point of the tick's line; only segments inside every face of some box go on. Then on
those, the same test on the container's own planes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INSIDE_EPS = 1e-9  # m: on-the-plane tolerance for "inside the cavity"
NONE, CAPTURE, DEFLECT = 0, 1, 2


@dataclass(frozen=True)
class Body:
    """A container as the particles see it, in its body frame.

    Attributes
    ----------
    normals : ndarray (F, 3)
        Outward unit normals of the cavity's face planes.
    d_cavity, d_outer : ndarray (F,)
        Plane offsets of the cavity and of the outer solid (n . x <= d inside).
    mouth : int
        Index of the mouth plane (shared by cavity and outer: the rim plane).
    box : ndarray (2, 3) or None
        The outer solid's bounding box (`outer_box`), for the broad phase.
    """

    normals: np.ndarray
    d_cavity: np.ndarray
    d_outer: np.ndarray
    mouth: int
    box: np.ndarray | None = None  # (2, 3): min and max corner of the outer solid; None: no broad phase


@dataclass
class BodyPose:
    """Where a body is this tick: rotation and translation now and one tick ago, the level."""

    R: np.ndarray
    t: np.ndarray
    R_prev: np.ndarray
    t_prev: np.ndarray
    level_y: float  # world height of the liquid surface (the bottom when empty)
    axis_point: np.ndarray  # world C, for the outward spill push


@dataclass
class Hits:
    """Per particle, the earliest event over all bodies.

    ``t`` in [0, 1] along the tick's segment (inf: none), ``kind`` (NONE, CAPTURE, DEFLECT),
    ``body`` index (-1: none) and ``face`` (the plane hit, for DEFLECT).
    """

    t: np.ndarray
    kind: np.ndarray
    body: np.ndarray
    face: np.ndarray


def outer_box(normals: np.ndarray, d_outer: np.ndarray, inside: np.ndarray, margin: float = 1e-6) -> np.ndarray:
    """(2, 3) min and max corner, ``margin`` m out, of the solid n . x <= d_outer: the box of
    its vertices (scipy's halfspace intersection about ``inside``, a point within it)."""
    from scipy.spatial import HalfspaceIntersection

    vertices = HalfspaceIntersection(
        np.column_stack([normals, -d_outer]), np.asarray(inside, dtype=float)
    ).intersections
    return np.array([vertices.min(0) - margin, vertices.max(0) + margin])


def stack(bodies: list[Body]) -> dict:
    """Pad the bodies' planes to a common count F, plane-major: arrays (F, B, 3) and (F, B).

    A padding plane (n = 0, d = 1) has s = -1 everywhere: always inside, never crossed. Planes
    come first because every test reduces over them, and numpy reduces over a leading axis
    (row by row, vectorised) many times faster than over a short trailing one.
    """
    F = max(len(b.d_cavity) for b in bodies)
    B = len(bodies)
    n = np.zeros((F, B, 3))
    dc = np.ones((F, B))
    do = np.ones((F, B))
    for i, b in enumerate(bodies):
        k = len(b.d_cavity)
        n[:k, i], dc[:k, i], do[:k, i] = b.normals, b.d_cavity, b.d_outer
    mouth = np.array([b.mouth for b in bodies])
    thick = (do - dc)[:, :, None]
    boxes = np.array([b.box if b.box is not None else [[-np.inf] * 3, [np.inf] * 3] for b in bodies])  # (B, 2, 3)
    return {
        # the boxes' six planes (6, B, 3) and (6, B): +x, +y, +z at the max corner, -x, -y, -z at the min
        "box_n": np.broadcast_to(np.concatenate([np.eye(3), -np.eye(3)])[:, None], (6, B, 3)).copy(),
        "box_d": np.concatenate([boxes[:, 1].T, -boxes[:, 0].T]),
        "n": n,
        "d_cavity": dc,
        "d_outer": do,
        "mouth": mouth[:, None],
        "thick": thick,
        # the outer solid's planes and the cavity's as one stack: offsets from the
        # cavity's, and the "inside" tolerance of each
        "offsets": np.stack([thick, np.zeros_like(thick)]),
        "inside_tol": np.array([0.0, INSIDE_EPS])[:, None, None, None],
        # the rim test's bound per cavity plane (F, B, 1): none (inf) on the mouth's
        "rim_tol": np.where((np.arange(F)[:, None] == mouth[None, :])[:, :, None], np.inf, INSIDE_EPS),
    }


def _distances(p: np.ndarray, n_b: np.ndarray, d_b: np.ndarray, R: np.ndarray, t: np.ndarray):
    """Signed distances (F, B, m) of world points p (m, 3) to the planes n_b (F, B, 3),
    d_b (F, B) of bodies at poses R (B, 3, 3), t (B, 3)."""
    return _signed(_world_planes(n_b, d_b, R, t), p)


def _world_planes(n_b: np.ndarray, d_b: np.ndarray, R: np.ndarray, t: np.ndarray):
    """The planes n_b (F, B, 3), d_b (F, B) of bodies at poses R (B, 3, 3), t (B, 3) in the
    world frame: normals (F * B, 3) and offsets (F, B, 1), laid out for ``_signed``."""
    nw = np.einsum("bij,fbj->fbi", R, n_b)  # world normals (F, B, 3)
    dw = d_b + np.einsum("fbi,bi->fb", nw, t)
    F, B = d_b.shape
    return nw.reshape(F * B, 3), dw[:, :, None]


def _signed(world: tuple, p: np.ndarray) -> np.ndarray:
    """Signed distances (F, B, m) of world points p (m, 3) to the world planes ``world``."""
    nw, dw = world
    out = (nw @ p.T).reshape(dw.shape[0], dw.shape[1], len(p))
    out -= dw  # in place: the same difference, one array fewer
    return out


def _posed_planes(planes: dict, poses: list[BodyPose], prev: bool, which: str = "cavity") -> tuple:
    """``_world_planes`` of the cavities (``which``: or of the "box"es) at the poses' previous
    (``prev``) or current poses.

    Kept in ``planes`` for the last two distinct pose sets, keyed on the poses' exact bytes:
    a still body (most ticks) and the previous pose of a moving one (the last tick's current
    pose) are not transformed again, and a changed value can never hit a stale entry.
    """
    Rs = [q.R_prev if prev else q.R for q in poses]
    ts = [q.t_prev if prev else q.t for q in poses]
    key = b"".join([R.tobytes() for R in Rs] + [t.tobytes() for t in ts])
    cache = planes.setdefault(f"posed {which}", {})
    if key not in cache:
        if len(cache) >= 2:
            del cache[next(iter(cache))]  # the oldest pose set
        n, d = (planes["box_n"], planes["box_d"]) if which == "box" else (planes["n"], planes["d_cavity"])
        cache[key] = _world_planes(n, d, np.stack(Rs), np.stack(ts))
    return cache[key]


def _clip(s0: np.ndarray, s1: np.ndarray):
    """Cyrus-Beck from signed distances (..., F, B, m): t_enter, t_exit (..., B, m) and the
    per-plane t_in, t_out (..., F, B, m).

    The segment meets the set when t_enter <= t_exit (t itself is not clamped to [0, 1]); the
    entry face is t_in.argmax(-3), the exit face t_out.argmin(-3). Call it under
    np.errstate(divide="ignore", invalid="ignore"): a plane parallel to the motion divides by 0.
    For finite s0, s1, t = s0 / (s0 - s1) is +inf exactly when the plane is parallel (den = 0)
    and the segment outside it (s0 > 0): a nonzero den is at least half of s0's ulp (or
    |s0| / 2), so |t| <= 2^54 never overflows. ``_liquid`` finds a level miss the same way.
    """
    den = s0 - s1  # -(s1 - s0) exactly, so t = -s0 / (s1 - s0) exactly
    t = s0 / den
    t_in = np.where(den > 0, t, -np.inf)
    t_out = np.where(den < 0, t, np.inf)
    te = t_in.max(-3)
    te[(t == np.inf).any(-3)] = np.inf  # parallel and outside: a miss
    return te, t_out.min(-3), t_in, t_out


def hits(planes: dict, poses: list[BodyPose], p0: np.ndarray, p1: np.ndarray) -> Hits:
    """The earliest capture or wall hit of each segment p0 -> p1 (world (m, 3)) over all bodies."""
    m = len(p0)
    out = Hits(np.full(m, np.inf), np.zeros(m, np.int8), np.full(m, -1), np.zeros(m, np.intp))
    if not poses or m == 0:
        return out
    near, ev = near_hits(planes, poses, p0, p1)
    if len(near):
        out.t[near], out.kind[near], out.body[near], out.face[near] = ev
    return out


def near_hits(planes: dict, poses: list[BodyPose], p0: np.ndarray, p1: np.ndarray):
    """``hits`` for the segments the pre-test cannot set aside only: their indices ``near``
    (k,) into p0 and their (t, kind, body, face) (k,) each; (near, None) when k = 0.

    Most ticks only a few segments are near a wall: the caller works on those alone.
    """
    level = np.array([q.level_y for q in poses])[:, None]
    boxed = _broad(planes, poses, p0, p1)
    p0, p1 = p0[boxed], p1[boxed]
    c0 = _signed(_posed_planes(planes, poses, True), p0)
    c1 = _signed(_posed_planes(planes, poses, False), p1)
    y0, y1 = p0[:, 1], p1[:, 1]
    near = np.flatnonzero(~_quiet(c0, c1, y0, y1, level, planes["thick"]).all(0))
    if not len(near):
        return near, None
    # take(), not c0[:, :, near]: fancy indexing would lay the copy out segment-major
    return boxed[near], _events(planes, level, c0.take(near, 2), c1.take(near, 2), y0[near], y1[near])


def _broad(planes: dict, poses: list[BodyPose], p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Indices of the segments inside every face of some body's box at both ends (the broad
    phase, module docstring): the only ones that can meet a body this tick."""
    b0 = _signed(_posed_planes(planes, poses, True, "box"), p0)
    b1 = _signed(_posed_planes(planes, poses, False, "box"), p1)
    return np.flatnonzero((np.minimum(b0, b1) <= 0).all(0).any(0))


def _quiet(c0, c1, y0, y1, level, thick) -> np.ndarray:
    """Per body and segment (B, m): nothing can happen there this tick (a cheap pre-test), from
    the signed distances c0, c1 (F, B, m) at both ends, the heights y0, y1 (m,), the levels
    (B, 1) and the wall thicknesses (F, B, 1), all in metres.

    Either the segment lies wholly outside one face plane of the outer solid (free fall in the
    open, the most common case), or it lies wholly inside the cavity and above the liquid (a
    drop falling inside a container): no plane is crossed, so there is no event.
    """
    clear = (np.minimum(c0, c1) > thick).any(0)
    inner = np.maximum(c0, c1).max(0) < 0
    return clear | (inner & (np.minimum(y0, y1) > level))  # both ends above the level


def _events(planes, level, c0, c1, y0, y1):
    """Per segment (given its signed distances (F, B, m) at both ends, its heights (m,) and the
    bodies' levels (B, 1)), the earliest event over the bodies: t, kind, body, face (m,)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        # [0]: the outer solid's planes, [1]: the cavity's, clipped in one go (F, B, m each)
        s0, s1 = c0 - planes["offsets"], c1 - planes["offsets"]
        o0, o1 = s0[0], s1[0]
        in_outer, inside = (s0 <= planes["inside_tol"]).all(1)
        in_wall = ~inside & in_outer
        enter, leave, t_in, t_out = _clip(s0, s1)
        # Outside: enter the outer solid through the mouth, inside the cavity's rim, or bounce.
        te, tx = enter[0], leave[0]
        f_in = t_in[0].argmax(0)
        # ~(inside | in_outer) is ~inside & ~in_wall: outside both
        hit = ~(inside | in_outer) & (te <= tx) & (te >= 0) & (te <= 1)
        # inside the rim: within every cavity plane but the mouth's (whose bound is inf)
        rim_ok = (c0 + np.where(hit, te, 0.0) * (c1 - c0)) <= planes["rim_tol"]
        mouth_in = hit & (f_in == planes["mouth"]) & rim_ok.all(0)
        bounce = hit & ~mouth_in
        # In the cavity (from the start, or from the mouth on): the liquid, or a wall from inside.
        start = np.where(inside, 0.0, np.where(mouth_in, te, np.nan))
        cx = leave[1]
        li, lo = _liquid(enter[1], cx, y0 - level, y1 - level)
    t_liq = np.maximum(li, start)
    cap = (t_liq <= lo) & (t_liq <= 1)  # NaN start compares False
    if len(level) > 1 and cap.any():
        cap &= ~_in_other(o0, o1, cap, t_liq)
    wall = ~cap & np.isfinite(start) & (cx <= 1) & (t_out[1].argmin(0) != planes["mouth"])
    # The cases are disjoint: a capture, a wall from inside, a bounce, or caught inside a wall
    # (the wall moved onto it: out through the nearest face, at once).
    t = np.where(
        cap, t_liq, np.where(wall, np.maximum(cx, start), np.where(bounce, te, np.where(in_wall, 0.0, np.inf)))
    )
    kind = np.where(cap | wall, CAPTURE, np.where(bounce | in_wall, DEFLECT, NONE))
    face = np.where(bounce, f_in, np.where(in_wall, o0.argmax(0), 0))
    best = t.argmin(0)
    cols = np.arange(t.shape[1])
    kb = kind[best, cols]
    return t[best, cols], kb, np.where(kb > 0, best, -1), face[best, cols]


def _liquid(ce, cx, l0, l1):
    """Entry and exit t (B, m) of the segment into the liquid: the cavity's clip (enter ``ce``,
    exit ``cx``) cut by the level plane, at signed heights l0, l1 (B, m) above it."""
    dl = l0 - l1
    t = l0 / dl
    li = np.maximum(ce, np.where(dl > 0, t, -np.inf))
    li[t == np.inf] = np.inf  # level with it (dl = 0), above (l0 > 0): a miss
    return li, np.minimum(cx, np.where(dl < 0, t, np.inf))


def _in_other(o0, o1, cap, t_liq):
    """(B, m): the capture in host body b at ``t_liq`` (B, m) along the segment (where ``cap``)
    lies inside another body's outer solid (signed distances o0, o1 (F, B, m) at the ends);
    that spot is the other's inside, not b's liquid. Only the captures are tested: (F, B) per
    capture, not per pair of bodies and segment."""
    host, seg = np.nonzero(cap)
    o_at = o0[:, :, seg] + t_liq[host, seg] * (o1[:, :, seg] - o0[:, :, seg])  # (F, B other, captures)
    inside = (o_at <= 0).all(0)
    inside[host, np.arange(len(seg))] = False  # the host's own outer solid holds its liquid
    out = np.zeros_like(cap)
    out[host, seg] = inside.any(0)
    return out
