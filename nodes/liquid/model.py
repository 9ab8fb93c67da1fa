"""The liquid model for the node: containers, faucets, particles, dipping, ripples, ledger.

Pure numpy. One ``step()`` is one fixed tick of 1 / rate_hz; :class:`FixedStepper` says how
many ticks a wall-clock frame owes, so the physics never depends on the frame rate.
"""

from __future__ import annotations

import math

import numpy as np

from liquidlab.messages import ContainerState, HeightField, InflowEvent, Ledger
from liquidlab.nodes.liquid.collide import stack
from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.liquid.dipping import dip, stands_in
from liquidlab.nodes.liquid.ledger import VolumeLedger
from liquidlab.nodes.liquid.particles import SOURCE_POUR, SOURCES, Faucet, ParticleSet, advance
from liquidlab.nodes.liquid.ripples import Ripples
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.checks import vector
from liquidlab.nodes.world.rotation import quat_to_matrix
from liquidlab.nodes.world.scene import SceneSpec

QUAT_TOLERANCE = 1e-3  # |q| may differ from 1 by this much (then it is normalised)
WORLD_LIMIT_M = 1e3  # a pose farther out than this is an error, not a lab position
POUR_SCATTER = 3e-4  # m: the spread of pour particles about the lip point


class InputError(ValueError):
    """A rejected input (a pose, a colour): names the topic field and the reason."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class FixedStepper:
    """A fixed-step accumulator: how many ticks of 1 / rate_hz are due at wall time ``now_s``.

    A stall catches up with at most ``max_catch_up_ticks`` ticks (the rest of the lost time
    is dropped), never with a bigger step. The first call starts the clock and returns 0.
    """

    def __init__(self, rate_hz: float, max_catch_up_ticks: int = 30) -> None:
        if rate_hz <= 0 or max_catch_up_ticks < 1:
            raise ValueError("FixedStepper: rate_hz must be > 0 and max_catch_up_ticks >= 1")
        self.rate_hz = rate_hz
        self.max_catch_up = max_catch_up_ticks
        self._t0: float | None = None
        self._done = 0

    def due(self, now_s: float) -> int:
        if self._t0 is None:
            self._t0 = now_s
            return 0
        owed = math.floor((now_s - self._t0) * self.rate_hz + 1e-9) - self._done
        if owed > self.max_catch_up:
            self._t0 += (owed - self.max_catch_up) / self.rate_hz
            owed = self.max_catch_up
        owed = max(owed, 0)
        self._done += owed
        return owed


class LiquidModel:
    """The whole liquid simulation of one scene.

    Parameters
    ----------
    scene : SceneSpec
        The validated scene; ``world.seed`` seeds the particle jitter, so the same scene and
        the same inputs give the same run.
    """

    def __init__(self, scene: SceneSpec) -> None:
        w = scene.world
        self.scene = scene
        self.dt = 1.0 / w.rate_hz
        self.gravity = w.gravity
        self.floor_y = w.floor_y
        self.particle_volume = 1e-6 / w.particles_per_ml
        self.rng = np.random.default_rng(w.seed)
        self.tick = 0
        self._list = [Container(c, self.dt) for c in scene.containers]
        self._by_name = {c.name: c for c in self._list}
        self._faucets = [Faucet(f, w.particles_per_ml, self.dt, i) for i, f in enumerate(scene.faucets)]
        #: what an inflow event's origin names, by a particle's origin index: faucets, then containers
        self.origins = (*(f.name for f in scene.faucets), *(c.name for c in scene.containers))
        self._particles = ParticleSet.empty()
        self._planes = stack([c.body for c in self._list]) if self._list else None
        self._ripples = {c.name: Ripples(scene.colour.grid_spacing, c.radius, self.dt) for c in self._list}
        self._velocity = {c.name: [0.0, 0.0, 0.0] for c in self._list}  # m/s, last tick's
        self._sections: dict = {}  # (name, outer) -> ((pose_version, y), section)
        self._dip_cache: dict = {}
        self._standing: dict = {}
        total = sum(c.volume for c in self._list)
        self._ledger = VolumeLedger(initial=total, in_containers=total)
        # Work done in the last tick (what was skipped shows as 0).
        self.stats = {"level_solves": 0, "particles": 0, "ripple_substeps": 0}

    def __getstate__(self) -> dict:
        """For a snapshot: the containers' stacked planes (and their pose cache) are made again
        from the containers, as each container makes again what its spec fixes."""
        return {k: v for k, v in self.__dict__.items() if k != "_planes"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._planes = stack([c.body for c in self._list]) if self._list else None

    # --- inputs --------------------------------------------------------------------------

    def _container(self, name: str, field: str) -> Container:
        if name not in self._by_name:
            raise InputError(field, f"unknown container {name!r} (known: {', '.join(self._by_name)})")
        return self._by_name[name]

    def set_pose(self, name: str, position, orientation) -> None:
        """Move a held container from the next tick on: frame origin (3,) m, quaternion wxyz.

        Raises InputError (a ValueError) for an unknown or fixed target, non-finite values or a
        quaternion whose norm is off 1 by more than 1e-3; the container keeps its last pose.
        """
        c = self._container(name, "/input/pose.target")
        if not c.held:
            raise InputError("/input/pose.target", f"container {name!r} is fixed, not held")
        p = _finite_vector(position, 3, "/input/pose.position")
        if np.abs(p).max() > WORLD_LIMIT_M:
            raise InputError("/input/pose.position", f"{p.tolist()} is more than {WORLD_LIMIT_M:g} m from the origin")
        q = _finite_vector(orientation, 4, "/input/pose.orientation")
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > QUAT_TOLERANCE:
            raise InputError("/input/pose.orientation", f"not a unit quaternion (|q| = {norm:.6g})")
        c.set_pose(p, quat_to_matrix(q / norm))

    def set_colour(self, name: str, rgba) -> None:
        """Set a container's average colour (from ``/colour/summary``); used for pouring."""
        c = self._container(name, "/colour/summary.name")
        v = _finite_vector(rgba, 4, "/colour/summary.average")
        if (v < 0).any() or (v > 1).any():
            raise InputError("/colour/summary.average", f"components must lie in [0, 1], got {v.tolist()}")
        c.colour = v

    def add_particles(self, positions, velocities, colour=(1.0, 1.0, 1.0, 1.0), volume: float | None = None) -> None:
        """Throw in particles (tests, scripts): they count as poured into the scene."""
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        vol = self.particle_volume if volume is None else float(volume)
        self._particles.add(pos, velocities, colour, vol, 0, self.dt, self.gravity)
        self._ledger.poured += vol * len(pos)

    # --- the tick -------------------------------------------------------------------------

    def step(self) -> list[InflowEvent]:
        """Advance one fixed tick; returns this tick's inflow events."""
        self.tick += 1
        for c in self._list:
            c.begin_tick()
        for f in self._faucets:
            self._ledger.poured += f.emit(self._particles, self.rng, self.dt, self.gravity)
        events = self._advance_particles()  # (its ripples placed with last tick's guests)
        for c in self._list:
            c.dipped_in, c.displaced = None, 0.0
        capacities = self._dip(events)
        for c in self._list:
            if c.name in capacities:  # a host's level was solved with what it holds
                self._pour(c, capacities[c.name])
            else:
                self._pour(c, c.capacity())
                c.update_level()
        self.stats = {
            "level_solves": sum(c.solves for c in self._list),
            "particles": len(self._particles),
            "ripple_substeps": self._step_ripples(),
        }
        self._ledger.in_containers = sum(c.volume for c in self._list)
        self._ledger.in_flight = float(self._particles.volume.sum())
        return events

    def _advance_particles(self) -> list[InflowEvent]:
        if len(self._particles) == 0:
            return []
        bodies = [c.body for c in self._list]
        poses = [c.pose() for c in self._list]
        spread = self.scene.world.air_spread * self.dt * self.dt  # m per tick, per axis
        push = self.rng.normal(0.0, spread, (len(self._particles), 3)) if spread > 0 else None
        captures, removed = advance(
            self._particles, bodies, poses, self.floor_y, self.dt, self.gravity, self._planes, push
        )
        self._ledger.removed += removed
        events = []
        for cap in captures:
            c = self._list[cap.container]
            total = float(cap.volume.sum())
            c.receive(total, cap.volume @ cap.colour / total)
            landed = self._on_surface(c, cap.positions)
            origins = [self.origins[o] if o >= 0 else "" for o in cap.origin.tolist()]
            events += [
                InflowEvent(container=c.name, position=p, volume=v, colour=col, source=SOURCES[s], origin=o)
                for p, v, col, s, o in zip(landed, cap.volume.tolist(), cap.colour, cap.source.tolist(), origins)
            ]
            self._place_ripples(c)  # at last tick's level: it is solved after pouring
            self._ripples[c.name].excite_drops(cap.positions, cap.volume)
        return events

    def _on_surface(self, c: Container, points: np.ndarray) -> np.ndarray:
        """Where captured liquid joins the body (N, 3): at the level, inside its cross-section.

        A particle caught on an inner wall above the level runs down to the surface: the
        event is where it arrives, not where it touched the wall (DESIGN 3.4).
        """
        out = np.array(points, dtype=np.float64)
        # Most drops land well inside: then the section has an area and clamping keeps them
        # where they are, so the section polygon (the costly part) is not needed.
        n_xz, n_y, d, bound = c.landing_planes()
        s = out[:, [0, 2]] @ n_xz + (c.level_y * n_y - d)
        if (s <= bound).all():
            out[:, 1] = c.level_y
            return out
        ring = self._section(c, c.level_y)
        if len(ring) >= 3:
            out[:, [0, 2]] = geo.clamp_into(ring[:, [0, 2]], out[:, [0, 2]])
            out[:, 1] = c.level_y
        return out

    def _dip(self, events: list) -> dict[str, float]:
        """Guests in their hosts' liquid; returns the capacities of the hosts."""
        capacities: dict[str, float] = {}
        for b, guests in self._hosts():
            out = dip(b, guests, self._dip_cache.setdefault(b.name, {}))
            if out is None:
                continue
            for event in out[0]:  # where the liquid joins its receiver's body
                into = self._by_name[event.container]
                event.position = self._on_surface(into, event.position[None])[0]
            events.extend(out[0])
            capacities[b.name] = out[1]
        return capacities

    def _hosts(self) -> list[tuple[Container, list[Container]]]:
        """Each host with its guests (DESIGN 3.6), the largest host first: a container standing
        in several (a tube in a cup in the tank) is the guest of the smallest."""
        hosts: dict[str, list[Container]] = {}
        for a in self._list:
            inside = [b for b in self._list if b is not a and self._stands_in(a, b)]
            if inside:
                hosts.setdefault(min(inside, key=lambda b: b.capacity()).name, []).append(a)
        return sorted(((self._by_name[n], g) for n, g in hosts.items()), key=lambda h: -h[0].capacity())

    def _stands_in(self, a: Container, b: Container) -> bool:
        """``stands_in(a, b)``, kept for the pair's poses (fixed pairs are tested once)."""
        key = (a.pose_version, b.pose_version)
        kept = self._standing.get((a.name, b.name))
        if kept is None or kept[0] != key:
            kept = self._standing[(a.name, b.name)] = (key, stands_in(a, b))
        return kept[1]

    def _pour(self, c: Container, capacity: float) -> None:
        """Excess over capacity leaves at F as particles (DESIGN 3.5)."""
        excess = c.volume - capacity
        if excess <= 0:
            return
        k = max(1, math.ceil(excess / self.particle_volume - 1e-9))
        pos, vel = c.pour_start()
        # a little seeded scatter, so that a tick's pour is a stream, not one stacked point
        pos = pos + self.rng.normal(0.0, POUR_SCATTER, (k, 3))
        origin = len(self._faucets) + self._list.index(c)
        self._particles.add(pos, vel, c.colour, excess / k, SOURCE_POUR, self.dt, self.gravity, origin)
        c.volume = capacity

    def _place_ripples(self, c: Container) -> None:
        guests = [a for a in self._list if a.dipped_in == c.name]
        key = (c.pose_version, *((a.name, a.pose_version) for a in guests))
        self._ripples[c.name].set_surface(
            c.centre(),
            c.level_y,
            key,
            lambda: self._section(c, c.level_y),
            lambda: [self._section(a, c.level_y, outer=True) for a in guests],
        )

    def _section(self, c: Container, y: float, outer: bool = False) -> np.ndarray:
        """``geo.section`` (K, 3) of c's cavity (or outer solid) at Y = y (m); do not modify it.

        The last one per solid is kept for its pose and height: a tick's drops landing at the
        edge and its ripple mask ask for the same section, and the next tick's drops for the
        one its ripples asked for at the level it ends with.
        """
        key = (c.pose_version, y)
        kept = self._sections.get((c.name, outer))
        if kept is None or kept[0] != key:
            kept = (key, geo.section(c.outer() if outer else c.cavity(), y))
            self._sections[(c.name, outer)] = kept
        return kept[1]

    def _step_ripples(self) -> int:
        subs = 0
        for c in self._list:
            r = self._ripples[c.name]
            # in Python floats: the same IEEE arithmetic as on (3,) arrays, without the calls
            v = [(a - b) / self.dt for a, b in zip(c.t.tolist(), c.t_prev.tolist())]
            accel = [(a - b) / self.dt for a, b in zip(v, self._velocity[c.name])]
            self._velocity[c.name] = v
            if c.volume <= 0.0:  # no liquid, no surface: nothing to ripple (nor to restore it)
                r.calm()
                continue
            if r.still and not any(a != 0 for a in accel) and not r.tilted:
                continue
            self._place_ripples(c)
            depth = c.level_y - c.bounds_y()[0]
            r.set_acceleration(np.array(accel), self.gravity, depth)
            subs += r.step(depth, self.gravity)
        return subs

    # --- outputs --------------------------------------------------------------------------

    def containers(self) -> list[ContainerState]:
        """The ``/liquid/containers`` list (DESIGN 2.3)."""
        return [c.state() for c in self._list]

    def ledger(self) -> Ledger:
        """The volume ledger (m^3) after this tick."""
        return self._ledger.record(self.tick)

    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 3) and colours (N, 4), float32."""
        return (self._particles.pos.astype(np.float32), self._particles.colour.astype(np.float32))

    def ripples(self, name: str) -> HeightField | None:
        """A container's ripple heights (``/liquid/ripples/NAME``), None while still and flat."""
        self._container(name, "ripples.name")
        return self._ripples[name].field()


def _finite_vector(value, n: int, field: str) -> np.ndarray:
    try:
        return vector(value, n, field)
    except ValueError as exc:
        raise InputError(field, str(exc).removeprefix(f"{field}: ")) from None
