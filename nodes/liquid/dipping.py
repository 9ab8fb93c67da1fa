"""Guests in a host's liquid (DESIGN 3.6, seed 2.3.2 and eq. 2.9).

A guest of host b is a container whose outer solid stands in b's cavity: a held cup dipped
into the tank, or a fixed cup standing in a water bath. b's level y solves V_b = f(y) with

    f(y) = v_b(y) - sum_k U_k(y) + sum_{k submerged} (v_k(y) - C_k)

U_k the volume of guest k's outer solid inside b's cavity below y, v_k its cavity's volume below
y and C_k its capacity. The guests are taken in the order of their outflow points F_k: where y
would pass F_k, b's liquid flows into guest k (``transfer`` events) until it is full, and past
that k is submerged, its cavity above F_k part of b's liquid body. Every move is between two
volumes, so the total is conserved exactly.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from liquidlab.messages import InflowEvent
from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.liquid.level import LevelResult
from liquidlab.nodes.world import geometry as geo


def stands_in(a: Container, b: Container) -> bool:
    """a's outer solid has its lowest point inside b's cavity, below b's brim: a is b's guest
    (and b, which holds a, is not a's)."""
    oa = a.outer()
    p = oa.vertices[np.argmin(oa.vertices[:, 1])]
    if p[1] >= b.outflow_point()[1]:
        return False
    n, d = b.cavity_planes()
    return bool((n @ p <= d).all())


def transfer_event(into: Container, point: np.ndarray, volume: float, colour, donor: str) -> InflowEvent:
    """A ``transfer`` inflow event, from ``donor``."""
    return InflowEvent(
        container=into.name,
        position=np.array(point, dtype=np.float64),
        volume=volume,
        colour=np.array(colour, dtype=np.float64),
        source="transfer",
        origin=donor,
    )


def move(src: Container, dst: Container, volume: float, point: np.ndarray) -> InflowEvent:
    """Move liquid from src to dst at ``point``; returns the inflow event (into dst)."""
    colour = src.colour.copy()
    volume = min(volume, src.volume)
    src.volume -= volume
    dst.receive(volume, colour)
    return transfer_event(dst, point, volume, colour, src.name)


def dip(b: Container, guests: list[Container], cache: dict) -> tuple[list[InflowEvent], float] | None:
    """Resolve b's guests for this tick.

    Sets b's level, moves liquid between b and its guests and sets each reached guest's
    ``dipped_in`` and ``displaced``. Returns (transfer events, b's capacity with its guests),
    or None when no guest reaches b's liquid (then nothing is changed and b's level is its
    own). ``cache`` keeps, per set of poses, the intersection solids and the level functions'
    values at the fixed heights (bracket ends, outflow points, b's brim), and across ticks the
    last level solved (the warm start).
    """
    b.update_level()
    if all(a.outer().vertices[:, 1].min() >= b.level_y for a in guests):
        cache.pop("last", None)  # out of the liquid: the next dip starts afresh
        return None
    key = (b.pose_version, *((a.name, a.pose_version) for a in guests))
    if cache.get("key") != key:
        solids = [_solid(a, b, cache) for a in guests]
        # a fixed guest's solid is asked at every level its host takes: from its profile
        parts = [
            geo.volume_profile(s) if not a.held else partial(geo.volume_area_below, s) for a, s in zip(guests, solids)
        ]
        cache.update(key=key, at={}, parts=[(_low(s), f) for s, f in zip(solids, parts)])
    events, capacity, submerged = _exchange(b, guests, cache["parts"], cache)
    for a, (low, below) in zip(guests, cache["parts"]):
        if low < b.level_y:
            a.dipped_in = b.name
            a.displaced = below(b.level_y)[0]
            if a in submerged:
                a.displaced -= geo.volume_below(a.cavity(), b.level_y) - a.capacity()
    return events, capacity


def _solid(a: Container, b: Container, cache: dict) -> geo.Polyhedron:
    """a's outer solid inside b's cavity, kept per pair of poses (a fixed guest's is made once
    while a held one moves)."""
    key = (a.name, a.pose_version, b.pose_version)
    kept = cache.setdefault("each", {})
    if key not in kept:
        kept[key] = geo.intersect(a.outer(), b.cavity(), b.cavity_planes())
        for old in [k for k in kept if k[0] == a.name and k != key]:
            del kept[old]
    return kept[key]


def _low(solid: geo.Polyhedron) -> float:
    """The solid's lowest y (m); infinite for an empty one."""
    return float(solid.vertices[:, 1].min()) if len(solid.vertices) else np.inf


def _level_function(b: Container, parts: list, submerged: list[Container]):
    """b's level function y -> (volume m^3, area m^2) with the guests' solids displacing (parts:
    (lowest y, its volume_area_below) each) and the ``submerged`` guests' cavities above their
    outflow points part of b's body."""

    def f(y: float) -> tuple[float, float]:
        v, area = b.volume_area_below(y)  # (closed form for a prism host: no clipping)
        for low, below in parts:
            if low < y:
                vi, ai = below(y)
                v, area = v - vi, area - ai
        for a in submerged:
            va, aa = a.volume_area_below(y)
            v, area = v + va - a.capacity(), area + aa
        return v, area

    return f


def _at(cache: dict, fun, k: int, y: float) -> float:
    """fun(y)[0] for the level function with the first k guests submerged, kept for these poses:
    the heights it is asked at here (bracket ends, outflow points, the brim) depend on the
    poses only, so each is evaluated once per pose, not per tick."""
    if (k, y) not in cache["at"]:
        cache["at"][(k, y)] = fun(y)[0]
    return cache["at"][(k, y)]


def _exchange(b: Container, guests: list[Container], parts: list, cache: dict):
    """Flow between b and its guests over their outflow points, lowest first, then b's level;
    returns (events, b's capacity, the submerged guests)."""
    lo, brim = b.bounds_y()[0], b.outflow_point()[1]
    reachable = sorted((a for a in guests if a.outflow_point()[1] < brim), key=lambda a: a.outflow_point()[1])
    events: list[InflowEvent] = []
    submerged: list[Container] = []
    for a in reachable:
        f = _level_function(b, parts, submerged)
        F, cap = a.outflow_point(), a.capacity()
        f_F = _at(cache, f, len(submerged), F[1])
        tiny = 1e-12 * cap  # round-off of capacities between poses: not worth an event
        if a.volume - cap > tiny and b.volume >= f_F:
            events.append(move(a, b, a.volume - cap, F))  # a's excess runs into b
        if b.volume <= f_F:
            _solve(b, f, len(submerged), lo, F[1], cache)
            break
        fill = min(b.volume - f_F, max(cap - a.volume, 0.0))
        if fill > tiny:
            events.append(move(b, a, fill, F))
        if b.volume - f_F <= 1e-12 * max(f_F, 1e-12):  # b and a share the level F
            b.set_level(LevelResult(float(F[1]), 0, 0.0))
            break
        submerged.append(a)
        lo = float(F[1])
    else:
        _solve(b, _level_function(b, parts, submerged), len(submerged), lo, brim, cache)
    everyone = _level_function(b, parts, reachable)
    return events, _at(cache, everyone, len(reachable), brim), submerged


def _solve(b: Container, fun, k: int, lo: float, hi: float, cache: dict) -> None:
    """b's level from fun = b.volume on [lo, hi], warm-started from the last level solved (for
    the same poses and submerged guests one Newton step from it, with its value and slope;
    else its height)."""
    last = cache.get("last")
    if last is None:
        warm = b.level_y
    elif last[0] == (cache["key"], k):
        warm = last[1].predict(b.volume)
    else:
        warm = last[1].y
    res = b.solve(fun, b.volume, lo, hi, warm, _at(cache, fun, k, lo), _at(cache, fun, k, hi))
    cache["last"] = ((cache["key"], k), res)
