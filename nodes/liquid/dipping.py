"""A held container a dipped into another container b's liquid (DESIGN 3.6, seed 2.3.2).

b's level y solves V_b = g(y) with g(y) = v_b(y) - U_ab(y), U_ab the volume of a's outer solid
inside b's cavity below y. When y would pass a's outflow point F_a, b's liquid flows into a
(``transfer`` events) until a is full; past that a is submerged, its cavity above F_a joins b's
liquid body, and V_b = g(y) + v_a(y) - V_m,a. Every move is between the two volumes, so the
total is conserved exactly.
"""

from __future__ import annotations

import numpy as np

from liquidlab.nodes.liquid import geometry as geo
from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.liquid.level import LevelResult


def _overlap(a: geo.Polyhedron, b: geo.Polyhedron) -> bool:
    """Bounding boxes overlap (a cheap reject before the exact intersection)."""
    return bool((a.vertices.min(0) <= b.vertices.max(0)).all()
                and (b.vertices.min(0) <= a.vertices.max(0)).all())


def transfer_event(into: Container, point: np.ndarray, volume: float, colour) -> dict:
    """A ``transfer`` inflow event."""
    return {"container": into.name, "position": np.asarray(point).tolist(), "volume": volume,
            "colour": np.asarray(colour, dtype=np.float64).tolist(), "source": "transfer"}


def move(src: Container, dst: Container, volume: float, point: np.ndarray) -> dict:
    """Move liquid from src to dst at ``point``; returns the inflow event (into dst)."""
    colour = src.colour.copy()
    volume = min(volume, src.volume)
    src.volume -= volume
    dst.receive(volume, colour)
    return transfer_event(dst, point, volume, colour)


def dip(a: Container, b: Container, cache: dict) -> tuple[list[dict], float] | None:
    """Resolve a dipped in b for this tick.

    Sets b's level, moves liquid between them and sets ``a.dipped_in`` / ``a.displaced``.
    Returns (transfer events, b's capacity with a in it), or None when a does not reach b's
    liquid (then nothing is changed and b's level is its own).
    """
    b.update_level()
    oa = a.outer()
    if oa.vertices[:, 1].min() >= b.level_y or not _overlap(oa, b.cavity()):
        return None
    key = (a.name, b.name, a.pose_version, b.pose_version)
    if cache.get("key") != key:
        cache["key"], cache["solid"] = key, geo.intersect(oa, b.cavity())
    inter = cache["solid"]
    if len(inter.vertices) == 0 or inter.vertices[:, 1].min() >= b.level_y:
        return None

    cav_b, cav_a = b.cavity(), a.cavity()

    def g(y: float) -> tuple[float, float]:
        vb, ab = geo.volume_area_below(cav_b, y)
        vi, ai = geo.volume_area_below(inter, y)
        return vb - vi, ab - ai

    def h(y: float) -> tuple[float, float]:
        (gv, gs), (va, aa) = g(y), geo.volume_area_below(cav_a, y)
        return gv + va - cap_a, gs + aa

    lo, _ = b.bounds_y()
    brim = b.outflow_point()[1]
    F = a.outflow_point()
    cap_a = a.capacity()
    reachable = F[1] < brim
    g_F = g(F[1])[0] if reachable else np.inf
    events = []
    tiny = 1e-12 * cap_a       # round-off of capacities between poses: not worth an event
    if a.volume - cap_a > tiny and b.volume >= g_F:
        events.append(move(a, b, a.volume - cap_a, F))          # a's excess runs into b
    submerged = False
    if b.volume > g_F:
        fill = min(b.volume - g_F, max(cap_a - a.volume, 0.0))
        if fill > tiny:
            events.append(move(b, a, fill, F))
        submerged = b.volume - g_F > 1e-12 * max(g_F, 1e-12)
        if submerged:
            b.solve(h, b.volume, F[1], brim)
        else:
            b.set_level(LevelResult(float(F[1]), 0, 0.0))
        b_capacity = h(brim)[0]
    else:
        b.solve(g, b.volume, lo, min(F[1], brim))
        b_capacity = g(brim)[0] if not reachable else h(brim)[0]
    a.dipped_in = b.name
    a.displaced = geo.volume_below(inter, b.level_y)
    if submerged:
        a.displaced -= geo.volume_below(cav_a, b.level_y) - cap_a
    return events, b_capacity
