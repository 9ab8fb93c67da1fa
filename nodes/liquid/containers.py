"""One container's state: pose, volume, level, capacity, outflow point and pouring (DESIGN 3.3, 3.5)."""

from __future__ import annotations

import numpy as np

from liquidlab.messages import ContainerState
from liquidlab.nodes.liquid.collide import Body, BodyPose, outer_box
from liquidlab.nodes.liquid.level import LevelResult, extrapolated_start, level_for_volume, solve_level
from liquidlab.nodes.liquid.particles import MAX_SPEED
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt, tilt_from_rotation
from liquidlab.nodes.world.scene import ContainerSpec

POUR_OUTWARD_SPEED = 0.05  # m/s: the small outward push of liquid leaving over the rim
LIP_CLEARANCE = 1e-3  # m: pour particles start this far outside the outer wall
# m: a point this far inside every cavity plane is inside the computed section polygon too
# (whose edges are off those planes by round-off only, ~1e-17 m)
SURELY_INSIDE_M = 1e-9
# |n_x|, |n_z| of a face's unit normal at most this: a horizontal face but for round-off
# (~1e-16). Across a container its height varies by far less than a section's on-plane
# tolerance (1e-12 of the size), so its vertices are all on one side or on the plane: it
# never gives a section an edge.
FLAT_NORMAL = 1e-15


class Container:
    """A container's geometry (cached per shape) and state (pose, volume, level).

    Volumes are m^3, lengths m, world frame unless a name says ``_b`` (body frame).
    """

    def __init__(self, spec: ContainerSpec, dt: float) -> None:
        self.spec = spec
        self.name = spec.name
        self.held = spec.role == "held"
        self.dt = dt
        self._shape()
        self.R = rotation_from_tilt(*np.radians(spec.tilt_deg))
        self.t = np.asarray(spec.base, dtype=np.float64)
        self.R_prev, self.t_prev = self.R.copy(), self.t.copy()
        self.pending: tuple[np.ndarray, np.ndarray] | None = None
        self.volume = spec.volume_ml * 1e-6
        self.colour = np.asarray(spec.colour, dtype=np.float64)
        self.dipped_in: str | None = None
        self.displaced = 0.0
        self.last_steps = 0
        self.solves = 0
        self.moved = False
        self.pose_version = 0
        self._cache: dict = {}
        self._turn_cache: dict = {}  # what only the rotation sets: kept through pure moves
        self._basis: tuple | None = None  # (R, base y, volume) of the last own level solve
        self._solved: tuple | None = None
        self._last: LevelResult | None = None
        self._trail: tuple = ()  # (pose_version, level) of the last two solves
        self.level_y = 0.0
        self.update_level()

    def _shape(self) -> None:
        """What the container's spec fixes: its cavity, walls, lips and enclosing sphere (body frame)."""
        spec = self.spec
        self.cavity_b = geo.cavity(spec)
        self.outer_b = geo.outer(spec)
        n, d = geo.planes(self.cavity_b)
        mouth = self.cavity_b.mouth
        assert mouth is not None  # geo.cavity's top face is its mouth
        self.centre_b, self.radius = geo.enclosing_sphere(spec)
        d_outer = d + spec.thickness * (np.arange(len(d)) != mouth)
        self.body = Body(n, d, d_outer, mouth, outer_box(n, d_outer, self.cavity_b.vertices.mean(0)))
        self.lips_b = self._lips()
        # prisms and boxes: the bottom face's area, for the closed-form level
        self.prism_base_area = geo.area_at(self.cavity_b, 0.0) if spec.shape in ("prism", "box") else None

    def __getstate__(self) -> dict:
        """For a snapshot: what the spec fixes is made again (`_shape`), and the caches are
        filled again by the next tick; pickling them cost more than the whole state."""
        fixed = ("cavity_b", "outer_b", "centre_b", "radius", "body", "lips_b", "prism_base_area")
        return {k: v for k, v in self.__dict__.items() if k not in fixed} | {"_cache": {}, "_turn_cache": {}}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._shape()

    # --- pose -----------------------------------------------------------------------------

    def set_pose(self, position: np.ndarray, R: np.ndarray) -> None:
        """Queue a validated pose; it takes effect at the next tick."""
        self.pending = (np.array(position, dtype=np.float64), np.array(R, dtype=np.float64))

    def begin_tick(self) -> None:
        """Shift the pose history and apply a queued pose."""
        self.R_prev, self.t_prev = self.R, self.t
        self.moved = False
        self.solves = 0
        if self.pending is not None:
            self.t, self.R = self.pending
            self.pending = None
            # (a == b).all(): np.array_equal for arrays of one shape, without its wrapper
            turned = not (self.R == self.R_prev).all()
            if turned or not (self.t == self.t_prev).all():
                self.moved = True
                self.pose_version += 1
                self._cache.clear()
                if turned:
                    self._turn_cache.clear()

    def point_velocity(self, p_b: np.ndarray) -> np.ndarray:
        """World velocity (m/s) of a body-frame point from the last pose change: 0 past
        MAX_SPEED, which no hand moves a container at: that pose change was a jump (a
        tracker's dropout ended, `r` pressed), not a motion to give the liquid."""
        v = ((self.R @ p_b + self.t) - (self.R_prev @ p_b + self.t_prev)) / self.dt
        return v if np.linalg.norm(v) <= MAX_SPEED else np.zeros(3)

    # --- world geometry (cached until the pose changes) ----------------------------------

    def _cached(self, key: str, make, cache: dict | None = None):
        cache = self._cache if cache is None else cache
        if key not in cache:
            cache[key] = make()
        return cache[key]

    def cavity(self) -> geo.Polyhedron:
        return self._cached("cavity", lambda: geo.transformed(self.cavity_b, self.R, self.t))

    def outer(self) -> geo.Polyhedron:
        return self._cached("outer", lambda: geo.transformed(self.outer_b, self.R, self.t))

    def cavity_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """The cavity's face planes in the world frame: normals (F, 3), offsets (F,) m."""

        def make():
            n = self.body.normals @ self.R.T
            return n, self.body.d_cavity + n @ self.t

        return self._cached("planes", make)

    def landing_planes(self) -> tuple:
        """The cavity planes for the model's landing test, kept for the pose: the normals'
        (x, z) parts (2, F), their y parts (F,), the offsets (F,) m and the bound on a landing
        point's signed distance (F,) m: -SURELY_INSIDE_M, or 0 for a horizontal face.

        A horizontal face (the mouth of an upright cup, whose level stands at it when the cup
        is full) bounds no section edge: with the level on its inner side (s <= 0) the section
        is the side faces' polygon, so a point surely inside those is inside the section.
        """

        def make():
            n, d = self.cavity_planes()
            flat = (np.abs(n[:, [0, 2]]) <= FLAT_NORMAL).all(1)
            return n[:, [0, 2]].T, n[:, 1], d, np.where(flat, 0.0, -SURELY_INSIDE_M)

        return self._cached("landing", make)

    def centre(self) -> np.ndarray:
        """C in the world frame (a cached array: do not modify it)."""
        return self._cached("centre", lambda: self.R @ self.centre_b + self.t)

    def outflow_index(self) -> int:
        """Index (into the cavity's vertices) of the outflow point F."""

        def make():
            m = self.cavity_b.faces[self.cavity_b.mouth]
            return int(m[np.argmin(self.cavity().vertices[m, 1])])

        # which mouth vertex is lowest depends on the rotation only
        return self._cached("outflow", make, self._turn_cache)

    def outflow_point(self) -> np.ndarray:
        return self.cavity().vertices[self.outflow_index()]

    def capacity(self) -> float:
        """V_m = v(F_y) at the current pose (m^3)."""
        # max(0, .): at a plane through the lowest vertex round-off can give -1e-20. A move
        # without a turn keeps it (v is translation invariant): not clipped again.
        return self._cached(
            "capacity", lambda: max(0.0, geo.volume_below(self.cavity(), self.outflow_point()[1])), self._turn_cache
        )

    def volume_area_below(self, y: float) -> tuple[float, float]:
        """v(y) (m^3) and the section area A(y) (m^2) of the cavity below the world plane Y = y.

        A prism or a box whose surface cuts only its side walls holds A_base x the axial height
        where the plane crosses the axis, with A = A_base / cos(tilt) (the closed form of
        _prism_level): exact without clipping. Anything else is clipped.
        """
        if self.prism_base_area is not None and self.R[1, 1] > 1e-6:
            bottom_top, top_bottom = self._cached("ring_span", self._ring_span)
            if bottom_top < y < top_bottom:
                axis_y = self.R[1, 1]
                return (self.prism_base_area * (y - self.t[1]) / axis_y, self.prism_base_area / axis_y)
        return geo.volume_area_below(self.cavity(), y)

    def _ring_span(self) -> tuple[float, float]:
        """The highest bottom vertex and the lowest top vertex in world y (m), prisms and boxes."""
        ys = self.cavity().vertices[:, 1]
        k = len(ys) // 2  # bottom ring first, then the top ring
        return float(ys[:k].max()), float(ys[k:].min())

    def bounds_y(self) -> tuple[float, float]:
        """The cavity's lowest and highest world y (m), kept for the pose (asked every tick by
        the ripples' depth)."""

        def make():
            ys = self.cavity().vertices[:, 1]
            return float(ys.min()), float(ys.max())

        return self._cached("bounds_y", make)

    # --- level -----------------------------------------------------------------------------

    def update_level(self) -> None:
        """Solve v(level) = volume, warm-started; skipped when pose and volume are unchanged."""
        key = (self.pose_version, self.volume)
        if self._solved == key:
            self.last_steps = 0
            return
        # After a pose change the last value and slope belong to another shape: warm-start
        # from heights only (the last one, or the last two extrapolated).
        same_pose = self._solved and self._solved[0] == self.pose_version
        warm = self._last if same_pose else self._moved_start()
        res = self._prism_level() or self._translated_level() or level_for_volume(self.cavity(), self.volume, warm)
        self.set_level(res)
        self._last = res
        self._solved = key
        self._basis = (self.R, float(self.t[1]), self.volume)
        self._trail = (self._trail + ((self.pose_version, res.y),))[-2:]

    def _moved_start(self) -> float:
        """A start for the first solve at a new pose (m): in a smooth move, solved on each of the
        last two poses, the level extrapolated from those two (one Newton step fewer); else
        the last level."""
        if (
            len(self._trail) == 2
            and self._trail[0][0] == self.pose_version - 2
            and self._trail[1][0] == self.pose_version - 1
        ):
            return extrapolated_start(self._trail[0][1], self._trail[1][1])
        return self.level_y

    def _translated_level(self) -> LevelResult | None:
        """After a move without a turn, holding the same volume: v is translation invariant, so
        the last own solution raised by the base's rise (m) solves it too, with the same
        residual up to round-off, and nothing is clipped. None when it does not apply."""
        basis, last = self._basis, self._last
        if basis is None or basis[2] != self.volume or not np.array_equal(basis[0], self.R):
            return None
        assert last is not None  # update_level sets _last with _basis
        return LevelResult(last.y + (float(self.t[1]) - basis[1]), 0, last.residual, last.value, last.slope)

    def _prism_level(self) -> LevelResult | None:
        """Closed form for prisms and boxes (numerics 2.2): while the surface cuts only the side
        walls, v = A_base x (axial height where the plane crosses the axis), so the level is
        exact without clipping. None when the surface would touch the bottom or the top."""
        if self.prism_base_area is None or self.volume <= 0:
            return None
        axis = self.R[:, 1]
        if axis[1] <= 1e-6:
            return None
        y = self.t[1] + axis[1] * self.volume / self.prism_base_area
        ring = self.cavity().vertices[:, 1]
        k = len(ring) // 2  # bottom ring first, then the top ring
        if not ring[:k].max() < y < ring[k:].min():
            return None
        return LevelResult(float(y), 0, 0.0, self.volume, self.prism_base_area / axis[1])

    def set_level(self, res: LevelResult) -> None:
        self.solves += 1
        self.level_y = res.y
        self.last_steps = res.steps
        self._solved = None
        self._basis = None  # set by update_level after its own solve

    def solve(
        self,
        fun,
        target: float,
        lo: float,
        hi: float,
        y0: float | None = None,
        f_lo: float | None = None,
        f_hi: float | None = None,
    ) -> LevelResult:
        """Set the level from a level function other than v (dipping, DESIGN 3.6); returns it.

        ``y0`` is the warm start (m; the current level when None); ``f_lo``, ``f_hi`` are
        fun(lo)[0] and fun(hi)[0] (m^3) where the caller already has them.
        """
        f_lo = fun(lo)[0] if f_lo is None else f_lo
        if target <= f_lo:
            res = LevelResult(lo, 0, 0.0)
        elif target >= (fun(hi)[0] if f_hi is None else f_hi):
            res = LevelResult(hi, 0, 0.0)
        else:
            res = solve_level(fun, target, lo, hi, self.level_y if y0 is None else y0)
        self.set_level(res)
        return res

    def receive(self, volume: float, colour: np.ndarray) -> None:
        """Add liquid; the average colour mixes by volume until the colour node sets it."""
        total = self.volume + volume
        if total > 0 and volume > 0:  # clipped: a convex mix must not round past [0, 1]
            mix = (self.colour * self.volume + np.asarray(colour) * volume) / total
            # np.clip's values (NaN too) without its wrapper, which costs more than the work
            self.colour = np.minimum(np.maximum(mix, 0.0), 1.0)
        self.volume = total

    # --- pouring ---------------------------------------------------------------------------

    def _lips(self) -> np.ndarray:
        """Body-frame start points (M, 3) of pour particles, one per mouth vertex.

        Each lies on the rim plane, just outside the outer wall, straight out from the axis.
        """
        m = self.cavity_b.faces[self.body.mouth]
        F = self.cavity_b.vertices[m]
        w = F - self.centre_b
        w[:, 1] = 0.0
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        n, d = self.body.normals, self.body.d_outer
        den = w @ n.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(den > 1e-12, (d - F @ n.T) / den, np.inf)
        return F + (t.min(1) + LIP_CLEARANCE)[:, None] * w

    def pour_start(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and velocity for liquid leaving at F: rim velocity plus outward push
        (3,) each; read-only.

        Not moved this tick, the rim's velocity is exactly 0 (its last pose has the same values)
        and the rest depends on the pose alone: a container pouring while still (the filled
        cup overflowing under the tap) keeps it for the pose.
        """
        if self.moved:
            return self._pour_start()
        return self._cached("pour_start", self._pour_start)

    def _pour_start(self) -> tuple[np.ndarray, np.ndarray]:
        """``pour_start`` computed."""
        m = self.cavity_b.faces[self.body.mouth]
        k = int(np.flatnonzero(m == self.outflow_index())[0])
        lip_b = self.lips_b[k]
        out_b = lip_b - self.cavity_b.vertices[m[k]]
        out_w = self.R @ (out_b / np.linalg.norm(out_b))
        out = (self.R @ lip_b + self.t, self.point_velocity(lip_b) + POUR_OUTWARD_SPEED * out_w)
        for a in out:
            a.flags.writeable = False  # it may be kept
        return out

    def pose(self) -> BodyPose:
        """The pose as the particle collision test needs it."""
        return BodyPose(self.R, self.t, self.R_prev, self.t_prev, self.level_y, self.centre())

    def state(self) -> ContainerState:
        """The container's entry in ``/liquid/containers`` (DESIGN 2.3), SI units."""
        C = self.centre()
        return ContainerState(
            name=self.name,
            base=self.t.copy(),
            centre=C,
            orientation=self._cached("orientation", lambda: matrix_to_quat(self.R), self._turn_cache).copy(),
            tilt=self._cached("tilt", lambda: tilt_from_rotation(self.R), self._turn_cache).copy(),
            volume=float(self.volume),
            level=float(self.level_y - C[1]),
            level_y=float(self.level_y),
            max_volume=float(self.capacity()),
            outflow_point=self.outflow_point(),
            displaced_volume=max(0.0, float(self.displaced)),
            dipped_in=self.dipped_in,
        )
