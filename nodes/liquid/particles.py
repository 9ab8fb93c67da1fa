"""Free-falling particles (DESIGN 3.4): emission, position Verlet, capture, walls, floor.

Particles are held as arrays (structure of arrays). Each carries its own volume, so liquid
poured out of a container (any amount) leaves as particles without rounding. The swept
collision test against the containers is in ``collide.py``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from liquidlab.nodes.liquid.collide import CAPTURE, DEFLECT, NONE, Body, BodyPose, near_hits, stack

__all__ = ["Body", "BodyPose", "ParticleSet", "Faucet", "Capture", "advance"]

SOURCE_FAUCET, SOURCE_POUR = 0, 1
SOURCES = ("faucet", "pour")

RESTITUTION = 0.2  # normal speed kept after hitting a wall (glass sheds liquid)
FRICTION = 0.3  # tangential speed lost at a hit
SPILL_SPEED = 0.1  # m/s: push off a rim or lid top, outwards, so nothing rests on a wall
# m/s: a container's point faster than this was teleported (it gives what it pours no speed),
# and no bounce flings a particle faster
MAX_SPEED = 10.0
SKIN = 1e-4  # m: a deflected particle is put this far outside the wall


@dataclass
class ParticleSet:
    """Particles in flight.

    Attributes
    ----------
    pos, prev : ndarray (n, 3)
        Position now and one tick ago (Verlet state), metres, world frame.
    colour : ndarray (n, 4)
        Linear RGBA.
    volume : ndarray (n,)
        m^3 per particle.
    source : ndarray (n,) int8
        SOURCE_FAUCET or SOURCE_POUR.
    origin : ndarray (n,) int16
        The faucet (a faucet's particle) or container (a pour's) it came from: an index into
        the model's origins, -1 for none (particles thrown in).
    """

    pos: np.ndarray
    prev: np.ndarray
    colour: np.ndarray
    volume: np.ndarray
    source: np.ndarray
    origin: np.ndarray

    @classmethod
    def empty(cls) -> ParticleSet:
        empty = np.zeros(0, np.int8), np.zeros(0, np.int16)
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0), *empty)

    def __len__(self) -> int:
        return len(self.volume)

    def add(self, pos, vel, colour, volume, source: int, dt: float, gravity: float, origin: int = -1) -> None:
        """Append particles at ``pos`` (k, 3) with velocity ``vel`` (k, 3) m/s.

        The Verlet history is started consistently, P(t - dt) = P - v dt + g dt^2 / 2, so the
        samples are exact for constant gravity (numerics 3.1).
        """
        pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
        k = len(pos)
        if k == 0:
            return
        prev = pos - np.asarray(vel, dtype=np.float64) * dt + _half_g_dt2(gravity, dt)
        self.pos = np.concatenate([self.pos, pos])
        self.prev = np.concatenate([self.prev, prev])
        # per-particle values filled in place (np.broadcast_to costs more than the copy)
        self.colour = _grown(self.colour, k, colour)
        self.volume = _grown(self.volume, k, volume)
        self.source = _grown(self.source, k, source)
        self.origin = _grown(self.origin, k, origin)

    def keep(self, mask: np.ndarray) -> None:
        """Drop every particle where ``mask`` is False."""
        if mask.all():  # most ticks drop none: five array copies saved
            return
        # take() with the indices found once: a boolean mask is searched again per array
        idx = mask.nonzero()[0]
        for name in ("pos", "prev", "colour", "volume", "source", "origin"):
            setattr(self, name, getattr(self, name).take(idx, 0))


@functools.lru_cache(maxsize=8)
def _half_g_dt2(gravity: float, dt: float) -> np.ndarray:
    """g dt^2 / 2 (3,) m, computed as the Verlet start always did; read-only, it is shared."""
    out = 0.5 * np.array([0.0, -gravity, 0.0]) * dt * dt
    out.flags.writeable = False
    return out


def _frozen(values) -> np.ndarray:
    """``values`` as a read-only float64 array."""
    out = np.array(values, dtype=np.float64)
    out.flags.writeable = False
    return out


def _grown(a: np.ndarray, k: int, value) -> np.ndarray:
    """A copy of ``a`` (n, ...) with k more rows, each set to ``value`` (broadcast)."""
    out = np.empty((len(a) + k,) + a.shape[1:], a.dtype)
    out[: len(a)] = a
    out[len(a) :] = value
    return out


class Faucet:
    """Emits rate * dt * N particles per tick, keeping the fractional remainder."""

    def __init__(self, spec, particles_per_ml: float, dt: float, origin: int = -1) -> None:
        self.spec, self.origin = spec, origin
        self.per_tick = spec.rate_ml_per_s * dt * particles_per_ml
        self.particle_volume = 1e-6 / particles_per_ml
        self.remainder = 0.0
        # the spec's tuples as arrays once, not at every emission (read-only: shared)
        self._position, self._velocity, self._colour = (_frozen(v) for v in (spec.position, spec.velocity, spec.colour))

    def count(self) -> int:
        """Particles to emit this tick (the remainder carries to the next)."""
        total = self.per_tick + self.remainder
        k = math.floor(total)
        self.remainder = total - k
        return k

    def emit(self, particles: ParticleSet, rng: np.random.Generator, dt: float, gravity: float) -> float:
        """Add this tick's particles; returns the volume poured (m^3)."""
        k = self.count()
        if k == 0:
            return 0.0
        jitter = rng.normal(0.0, self.spec.spread, (k, 3)) if self.spec.spread > 0 else 0.0
        pos = self._position + jitter
        particles.add(pos, self._velocity, self._colour, self.particle_volume, SOURCE_FAUCET, dt, gravity, self.origin)
        return k * self.particle_volume


@dataclass
class Capture:
    """Particles that became volume this tick in one container: world positions (k, 3),
    volumes (k,) m^3, colours (k, 4), sources and origins (k,)."""

    container: int
    positions: np.ndarray
    volume: np.ndarray
    colour: np.ndarray
    source: np.ndarray
    origin: np.ndarray


def _carried(p: np.ndarray, pose: BodyPose) -> np.ndarray:
    """Points (k, 3) at the previous pose, carried along to the current pose."""
    return (p - pose.t_prev) @ pose.R_prev @ pose.R.T + pose.t


def _bounce(p0, p1, t, body: Body, face, pose: BodyPose, dt: float):
    """Position and velocity (world) of particles deflected off a body's outer face."""
    n_w = body.normals[face] @ pose.R.T
    d_w = body.d_outer[face] + n_w @ pose.t
    start = _carried(p0, pose)
    hit = start + t[:, None] * (p1 - start)
    s = np.einsum("ij,ij->i", hit, n_w) - d_w
    pos = hit + (SKIN - s)[:, None] * n_w
    rel = (p1 - start) / dt
    vn = np.einsum("ij,ij->i", rel, n_w)[:, None]
    vel = (1 - FRICTION) * (rel - vn * n_w) + (np.maximum(vn, 0) - RESTITUTION * np.minimum(vn, 0)) * n_w
    vel += (pos - ((pos - pose.t) @ pose.R @ pose.R_prev.T + pose.t_prev)) / dt  # the wall's own
    top = n_w[:, 1] > 0.7
    if top.any():  # drops landing on a rim or a top face slide off, away from the axis
        away = pos[top] - pose.axis_point
        away[:, 1] = 0.0
        norm = np.linalg.norm(away, axis=1, keepdims=True)
        vel[top] += SPILL_SPEED * np.where(norm > 0, away / np.maximum(norm, 1e-300), [1.0, 0, 0])
    speed = np.linalg.norm(vel, axis=1, keepdims=True)
    vel *= np.minimum(1.0, MAX_SPEED / np.maximum(speed, 1e-300))
    return pos, vel


def advance(
    ps: ParticleSet,
    bodies: list[Body],
    poses: list[BodyPose],
    floor_y: float,
    dt: float,
    gravity: float,
    planes: dict | None = None,
    push: np.ndarray | None = None,
) -> tuple[list[Capture], float]:
    """One Verlet tick with captures, bounces and floor removal.

    ``planes`` is ``collide.stack(bodies)``, cached by the caller; ``push`` (N, 3) m, the air's
    displacement of each particle this tick (R_i, DESIGN 3.4), or None. Returns the captures
    (to become volume; already dropped from ``ps``) and the volume removed below the floor (m^3).
    """
    if len(ps) == 0:
        return [], 0.0
    gdd = np.array([0.0, -gravity, 0.0]) * dt * dt
    p0 = ps.pos
    p1 = 2.0 * p0  # 2 p0 - prev + g dt^2, in place: the same sums
    p1 -= ps.prev
    p1 += gdd
    if push is not None:
        p1 += push
    new_prev = p0
    captures, gone = [], None  # gone: indices of the captured particles
    if bodies:
        near, h = near_hits(planes if planes is not None else stack(bodies), poses, p0, p1)
        if h is not None:
            captures, gone, new_prev = _resolve(ps, bodies, poses, p0, p1, near, h, dt, gdd)
    ps.pos, ps.prev = p1, new_prev
    below = p1[:, 1] < floor_y
    if gone is not None:
        below[gone] = False  # captured first: a capture is never also removed
    removed = float(ps.volume[below].sum()) if below.any() else 0.0
    keep = ~below
    if gone is not None:
        keep[gone] = False
    ps.keep(keep)
    return captures, removed


def _resolve(ps: ParticleSet, bodies, poses, p0, p1, near, h, dt: float, gdd):
    """Captures and bounces of the segments ``near`` (k,) with events h = (t, kind, body,
    face) (k,) each: returns the captures, the captured particles' indices (or None) and the
    Verlet history (``p0``, or a copy of it with the bounced rows restarted). Bounced rows of
    p1 are moved in place."""
    t, kind, body, face = h
    captures, gone, new_prev = [], [], p0
    for k in sorted(set(body[kind != NONE].tolist())):
        pose, of_k = poses[k], body == k
        sel = of_k & (kind == CAPTURE)
        if sel.any():
            cap = near[sel]
            start = _carried(p0[cap], pose)
            pts = start + t[sel, None] * (p1[cap] - start)
            captures.append(Capture(int(k), pts, ps.volume[cap], ps.colour[cap], ps.source[cap], ps.origin[cap]))
            gone.append(cap)
        sel = of_k & (kind == DEFLECT)
        if sel.any():
            bnc = near[sel]
            pos, vel = _bounce(p0[bnc], p1[bnc], t[sel], bodies[k], face[sel], pose, dt)
            p1[bnc] = pos
            if new_prev is p0:
                new_prev = p0.copy()
            new_prev[bnc] = pos - vel * dt + 0.5 * gdd
    return captures, (np.concatenate(gone) if gone else None), new_prev
