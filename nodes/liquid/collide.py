"""Swept collision of particle segments with every container at once (DESIGN 3.4).

A container is a convex set of face planes n . x <= d in its body frame: the cavity, and the
outer solid (the same planes but the mouth's pushed out by the wall thickness). A particle's
tick is the segment from its previous position, seen in the container's previous pose, to its
new one, seen in the current pose; in the body frame that motion is a straight line, so the
signed distance to a plane goes linearly from s0 to s1, and Cyrus-Beck clipping needs only
s0 and s1. A moving wall therefore cannot sweep past a particle either. All containers are
handled in one set of array operations: planes are padded to a common count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INSIDE_EPS = 1e-9      # m: on-the-plane tolerance for "inside the cavity"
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
    """

    normals: np.ndarray
    d_cavity: np.ndarray
    d_outer: np.ndarray
    mouth: int


@dataclass
class BodyPose:
    """Where a body is this tick: rotation and translation now and one tick ago, the level."""

    R: np.ndarray
    t: np.ndarray
    R_prev: np.ndarray
    t_prev: np.ndarray
    level_y: float          # world height of the liquid surface (the bottom when empty)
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


def stack(bodies: list[Body]) -> dict:
    """Pad the bodies' planes to a common count: arrays (B, F, 3) and (B, F).

    A padding plane (n = 0, d = 1) has s = -1 everywhere: always inside, never crossed.
    """
    F = max(len(b.d_cavity) for b in bodies)
    B = len(bodies)
    n = np.zeros((B, F, 3))
    dc = np.ones((B, F))
    do = np.ones((B, F))
    for i, b in enumerate(bodies):
        k = len(b.d_cavity)
        n[i, :k], dc[i, :k], do[i, :k] = b.normals, b.d_cavity, b.d_outer
    mouth = np.array([b.mouth for b in bodies])
    return {"n": n, "d_cavity": dc, "d_outer": do, "mouth": mouth,
            "not_mouth": np.arange(F)[None, :] != mouth[:, None]}


def _distances(p: np.ndarray, n_b: np.ndarray, d_b: np.ndarray, R: np.ndarray, t: np.ndarray):
    """Signed distances (m, B, F) of world points p (m, 3) to planes at poses R (B,3,3), t (B,3)."""
    nw = np.einsum("bij,bfj->bfi", R, n_b)                  # world normals (B, F, 3)
    dw = d_b + np.einsum("bfi,bi->bf", nw, t)
    B, F = d_b.shape
    return (p @ nw.reshape(B * F, 3).T).reshape(len(p), B, F) - dw


def _clip(s0: np.ndarray, s1: np.ndarray, faces: bool = True):
    """Cyrus-Beck from signed distances (..., F): t_enter, t_exit, entry face, exit face.

    The segment meets the set when t_enter <= t_exit (t itself is not clamped to [0, 1]).
    The faces are None unless asked for.
    """
    den = s1 - s0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -s0 / den
    t_in = np.where(den < 0, t, -np.inf)
    t_out = np.where(den > 0, t, np.inf)
    miss = ((den == 0) & (s0 > 0)).any(-1)
    te, tx = t_in.max(-1), t_out.min(-1)
    te[miss] = np.inf
    if not faces:
        return te, tx, None, None
    return te, tx, t_in.argmax(-1), t_out.argmin(-1)


def hits(planes: dict, poses: list[BodyPose], p0: np.ndarray, p1: np.ndarray) -> Hits:
    """The earliest capture or wall hit of each segment p0 -> p1 (world (m, 3)) over all bodies."""
    m = len(p0)
    out = Hits(np.full(m, np.inf), np.zeros(m, np.int8), np.full(m, -1), np.zeros(m, np.intp))
    if not poses or m == 0:
        return out
    R = np.stack([q.R for q in poses])
    T = np.stack([q.t for q in poses])
    Rp = np.stack([q.R_prev for q in poses])
    Tp = np.stack([q.t_prev for q in poses])
    n, dc = planes["n"], planes["d_cavity"]
    c0 = _distances(p0, n, dc, Rp, Tp)
    c1 = _distances(p1, n, dc, R, T)
    thick = planes["d_outer"] - dc                       # (B, F) >= 0
    # Most segments lie wholly outside one face plane of every outer solid (free fall in the
    # open): nothing can happen to them, so only the others are clipped.
    clear = ((c0 > thick) & (c1 > thick)).any(-1).all(-1)
    near = np.flatnonzero(~clear)
    if len(near):
        ev = _events(planes, poses, c0[near], c1[near], p0[near, 1], p1[near, 1], thick)
        out.t[near], out.kind[near], out.body[near], out.face[near] = ev
    return out


def _events(planes, poses, c0, c1, y0, y1, thick):
    """Per segment (given its signed distances (m, B, F) at both ends and its heights (m,)),
    the earliest event over the bodies: t, kind, body, face."""
    m, B, _ = c0.shape
    o0, o1 = c0 - thick, c1 - thick
    mouth = planes["mouth"][None, :]                     # (1, B)
    t = np.full((m, B), np.inf)
    kind = np.zeros((m, B), np.int8)
    face = np.zeros((m, B), np.intp)

    inside = (c0 <= INSIDE_EPS).all(-1)
    in_wall = ~inside & (o0 <= 0).all(-1)
    # Outside: enter the outer solid through the mouth, inside the cavity's rim, or bounce.
    te, tx, f_in, _ = _clip(o0, o1)
    hit = ~inside & ~in_wall & (te <= tx) & (te >= 0) & (te <= 1)
    at = np.where(hit, te, 0.0)[..., None]
    rim_ok = ((c0 + at * (c1 - c0)) <= INSIDE_EPS) | ~planes["not_mouth"][None]
    mouth_in = hit & (f_in == mouth) & rim_ok.all(-1)
    bounce = hit & ~mouth_in
    t[bounce], kind[bounce], face[bounce] = te[bounce], DEFLECT, f_in[bounce]
    # In the cavity (from the start, or from the mouth on): the liquid, or a wall from inside.
    start = np.where(inside, 0.0, np.where(mouth_in, te, np.nan))
    level = np.array([q.level_y for q in poses])[None, :, None]
    l0 = np.concatenate([c0, np.broadcast_to(y0[:, None, None] - level, (m, B, 1))], -1)
    l1 = np.concatenate([c1, np.broadcast_to(y1[:, None, None] - level, (m, B, 1))], -1)
    li, lo, _, _ = _clip(l0, l1, faces=False)
    t_liq = np.maximum(li, start)
    cap = (t_liq <= lo) & (t_liq <= 1)                      # NaN start compares False
    if B > 1 and cap.any():
        # Not where another container stands in this one's liquid: that spot is its inside.
        at = np.where(cap, t_liq, 0.0)[:, :, None, None]
        o_at = o0[:, None] + at * (o1 - o0)[:, None]         # (m, B host, B other, F)
        in_other = (o_at <= 0).all(-1) & ~np.eye(B, dtype=bool)[None]
        cap &= ~in_other.any(-1)
    _, cx, _, fx = _clip(c0, c1)
    wall = ~cap & np.isfinite(start) & (cx <= 1) & (fx != mouth)
    t[cap], kind[cap] = t_liq[cap], CAPTURE
    t[wall], kind[wall] = np.maximum(cx, start)[wall], CAPTURE
    # Caught inside a wall (the wall moved onto it): out through the nearest face, at once.
    f_near = o0.argmax(-1)
    t[in_wall], kind[in_wall], face[in_wall] = 0.0, DEFLECT, f_near[in_wall]

    best = t.argmin(1)
    rows = np.arange(m)
    kb = kind[rows, best]
    return t[rows, best], kb, np.where(kb > 0, best, -1), face[rows, best]
