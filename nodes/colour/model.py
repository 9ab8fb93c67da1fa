"""The colour model of a scene: every container's surface grid and DCS buffer, for the node.

Units: positions in metres (world frame), volumes in cubic metres, colours linear RGBA in
[0, 1]. Weights are in particle units: a volume v weighs N * v, N = ``particles_per_ml``
per millilitre, so a container's total weight is N times the liquid it holds.

In a scene with solutions the fields carry its species too (``nodes/chem/cells.py``): each
inflow brings the concentration its caller gives, and the images and the summary's average
are the cells' chemistry colour times their painted colour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from liquidlab.messages import ContainerColour, InflowEvent, SideColour, SurfaceColour, VolumeColour
from liquidlab.nodes.chem.cells import WHITE, CellChemistry
from liquidlab.nodes.colour.checks import GeometryError, InflowError, Outline, convex_hull, points
from liquidlab.nodes.colour.field import ColourField
from liquidlab.nodes.colour.side import SideBuffer
from liquidlab.nodes.colour.surface import SurfaceGrid
from liquidlab.nodes.colour.volume import VolumeField, colour_bytes
from liquidlab.nodes.world.checks import number, vector
from liquidlab.nodes.world.geometry import cavity as body_cavity
from liquidlab.nodes.world.scene import ContainerSpec

__all__ = ["ColourModel", "GeometryError", "InflowError"]

ML_PER_M3 = 1e6

#: An alpha this little below 1 is the rounding of a mix of opaque colours, not a
#: translucency: the liquid node averages colours by volume in float64 (``cap.volume @
#: cap.colour / total``: a dot product over a pairwise sum), which gives A = 1 - 3e-16. It
#: is taken as 1, so that an opaque liquid stays opaque (its Q_A stays P bit for bit and is
#: copied, not diffused: ``field.py``). 8 ulps of 1: no output can tell the two apart.
ALPHA_ROUNDING = 8 * float(np.finfo(np.float64).eps)


@dataclass
class _Container:
    spec: ContainerSpec
    surface: SurfaceGrid | None = None
    side: SideBuffer | None = None
    volume: VolumeField | None = None  # the liquid body's voxels, in volume mode
    pose: tuple | None = None  # (body-to-world rotation (3, 3), base (3,) m), once given
    side_ready: bool = False  # the side buffer's geometry is up to date
    side_valid: bool = False  # some front face has a width
    centre: np.ndarray | None = None
    level_y: float = 0.0
    section: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    outline: Outline | None = None  # an Outline of the section, for inflow checks (made
    # at the first check: a moving cup's changes each tick)
    cavity: np.ndarray | None = None  # the cavity's world vertices (V, 3), or None
    footprint: Outline | None = None  # an Outline of the cavity seen from above (made at the
    # first point outside the section)
    faces: list | None = None
    faces_flat: np.ndarray = field(default_factory=lambda: np.zeros(0))  # faces and normals stacked, to spot a change
    normals: np.ndarray | None = None
    pending: list = field(default_factory=list)  # inflows that came before any geometry
    dry_version: int = -1  # the surface field's version when last found empty


class ColourModel:
    """Colour diffusion for every container of a scene.

    Parameters
    ----------
    scene : SceneSpec
        ``launch/scene.py``'s scene: ``world.particles_per_ml``, ``colour.grid_spacing``,
        ``colour.layers``, ``colour.diffusion``, ``colour.sides`` and the containers'
        ``name``, ``volume_ml``, ``colour``, ``transparent`` are used.
    method, side_method : str, default: "auto"
        Diffusion method of the surface grids and of the DCS buffers
        (:data:`~liquidlab.nodes.colour.diffusion.METHODS`; ``"seed"`` and
        ``"seed_side"`` only for comparison).
    dtype : numpy dtype, default: float32
        Storage dtype of the colour fields.
    flat_tol : float, default: 1e-4
        Colour tolerance of the rest (equilibrium) test.
    """

    def __init__(
        self, scene, method: str = "auto", side_method: str = "auto", dtype=np.float32, flat_tol: float = 1e-4
    ):
        self.scene = scene
        self.per_m3 = float(scene.world.particles_per_ml) * ML_PER_M3
        self.spacing = float(scene.colour.grid_spacing)
        self.layers = int(scene.colour.layers)
        self.diffusion = float(scene.colour.diffusion)
        self.sides = scene.colour.sides == "dcs"
        self.voxel = float(scene.colour.voxel)  # m, the volume fields' spacing (volume mode)
        #: the chemistry of the cells, for a scene with solutions
        self.chem = CellChemistry(scene) if scene.solutions else None
        solutes = 0 if self.chem is None else self.chem.solutes
        self._options = dict(dtype=dtype, method=method, flat_tol=flat_tol, solutes=solutes)
        self._side_options = dict(dtype=dtype, method=side_method, flat_tol=flat_tol, solutes=solutes)
        self._containers = {c.name: _Container(c) for c in scene.containers}
        self.eye: np.ndarray | None = None
        #: containers whose side colour (DCS buffer or volume field) nobody draws: it takes its
        #: deposits and removals, but does not diffuse until someone does (see :meth:`step`)
        self.unseen: frozenset[str] = frozenset()
        self._queued: list = []  # checked inflows (container, position, weight, colour)
        self._reused: dict = {}  # (what, name) -> (field, field.version, value)

    def __getstate__(self) -> dict:
        """For a snapshot: the sums and images reused for an unchanged field are a cache (as
        big as the fields themselves), made again when next asked for."""
        return {**self.__dict__, "_reused": {}}

    # -- inputs -------------------------------------------------------------------------
    def update_container(
        self,
        name: str,
        section_polygon,
        level_y: float,
        centre,
        radius: float,
        holes=(),
        volume: float | None = None,
        cavity=None,
        pose=None,
        solids=(),
    ) -> None:
        """Set a container's surface geometry for this tick (re-masks, conserving colour).

        Parameters
        ----------
        name : str
            The container.
        section_polygon : array_like, shape (K, 3)
            Its cavity's cross-section at the level (world, m); K = 0 when empty.
        level_y : float
            World height of the level (m).
        centre : array_like, shape (3,)
            C, the centre of the cavity's enclosing sphere (world, m).
        radius : float
            r, that sphere's radius (m); fixed for a container.
        holes : sequence of array_like, shape (K_h, 3)
            Outer cross-sections of other containers cutting this surface (DESIGN 3.6).
        volume : float, optional
            Liquid held (m^3), used only on the first call, to start with N * volume of
            the container's colour instead of the scene's ``volume_ml`` (after a restart).
        cavity : array_like, shape (V, 3), optional
            The cavity's vertices (world, m). An inflow outside the section but over the
            cavity (seen from above) is then accepted: see :meth:`_check_inside`.
        pose : (array_like (3, 3), array_like (3,)), optional
            The body-to-world rotation and the base (m): where the volume field lies
            (``[colour] sides = "volume"``; without a pose a container has none).
        solids : sequence of Polyhedron
            The outer solids (world) of containers dipped into this one: the volume field's
            hole, as ``holes`` are the surface's.

        Raises
        ------
        GeometryError
            Unknown container or a malformed, non-finite or changed value; nothing changes.
        """
        self.flush()
        c = self._container(name, GeometryError)
        where = f"container {name!r}"
        section = points(section_polygon, f"{where}: section_polygon", GeometryError)
        if holes is None:
            holes = ()
        if not isinstance(holes, (list, tuple)):
            raise GeometryError(f"{where}: holes: expected a list of (K, 3) polygons")
        holes = [points(h, f"{where}: holes[{k}]", GeometryError) for k, h in enumerate(holes)]
        centre = vector(centre, 3, f"{where}: centre", GeometryError)
        level_y = number(level_y, f"{where}: level_y", GeometryError)
        radius = number(radius, f"{where}: radius", GeometryError)
        if radius <= 0:
            raise GeometryError(f"{where}: radius: must be > 0 (got {radius})")
        if c.surface is not None and not math.isclose(radius, c.surface.radius, rel_tol=1e-9):
            raise GeometryError(f"{where}: radius: changed from {c.surface.radius} to {radius}")
        if volume is not None:
            volume = number(volume, f"{where}: volume", GeometryError)
        if c.centre is None or not np.array_equal(centre, c.centre):
            c.side_ready = False  # the buffer's plane moved
        if c.side is not None:
            c.side.top_y = level_y
        if not np.array_equal(section, c.section):
            c.section, c.outline = section, None
        if cavity is not None:
            cavity = points(cavity, f"{where}: cavity", GeometryError)
        c.cavity, c.footprint = cavity, None  # the footprint is made again if needed
        c.centre, c.level_y = centre, level_y
        surface = self._create_surface(c, centre, radius, volume, holes) if c.surface is None else c.surface
        surface.update(section, level_y, centre, holes)
        if pose is not None and self.scene.colour.sides == "volume" and c.spec.transparent:
            rotation = np.asarray(pose[0], dtype=np.float64).reshape(3, 3)
            c.pose = (rotation, vector(pose[1], 3, f"{where}: pose base", GeometryError))
            self._place_volume(c, solids)

    def set_view(self, eye) -> None:
        """Set the eye position (3,) (m), or None when there is no viewer (no side buffers)."""
        self.flush()
        self.eye = None if eye is None else vector(eye, 3, "view: eye", GeometryError)
        for c in self._containers.values():
            c.side_ready = False

    def set_side_faces(self, name: str, faces, normals) -> None:
        """Set the liquid body's side faces (every face but the surface, bottom included).

        Parameters
        ----------
        faces : list of array_like, shape (k, 3), or None
            World polygons (m), k >= 3 each; None removes them (and the side buffer).
        normals : array_like, shape (F, 3)
            Their outward normals (see :func:`~liquidlab.nodes.colour.side.face_normals`).
        """
        self.flush()
        c = self._container(name, GeometryError)
        where = f"container {name!r}: side faces"
        if faces is None:  # no liquid body: no side buffer
            c.faces, c.normals, c.side_ready = None, None, False
            return
        if not isinstance(faces, (list, tuple)):
            raise GeometryError(f"{where}: expected a list of (k, 3) polygons")
        try:
            faces = [np.asarray(f, dtype=np.float64) for f in faces]
            normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError):
            raise GeometryError(f"{where}: faces and normals must be arrays of numbers") from None
        for k, f in enumerate(faces):
            if f.ndim != 2 or f.shape[1] != 3 or len(f) < 3:
                raise GeometryError(f"{where}[{k}]: expected shape (k >= 3, 3), got {f.shape}")
        if normals.shape != (len(faces), 3):
            raise GeometryError(f"{where}: normals: expected shape ({len(faces)}, 3), got {normals.shape}")
        # One array for the finite check and for "same as last tick" (the node sends every tick).
        flat = np.concatenate(faces + [normals]) if faces else normals
        if not np.isfinite(flat).all():
            raise GeometryError(f"{where}: faces and normals must be finite")
        if c.faces is None or c.faces_flat.shape != flat.shape or not np.array_equal(c.faces_flat, flat):
            c.faces, c.normals, c.faces_flat, c.side_ready = faces, normals, flat, False

    def inflow(self, event: InflowEvent, donor_name: str | None = None, solutes=None) -> np.ndarray | None:
        """Add one inflow event (a ``/liquid/inflow`` entry) to its container.

        The weight N * volume (m^3) is deposited at the active cell nearest to the event's
        position (and in the DCS buffer's top row at its column). A ``donor_name`` makes it a
        transfer: the same volume is taken from that container near the position, and the
        pigment taken is what arrives, so colour moves between containers exactly (then the
        event's colour is not used). ``solutes`` (S,) mol/m^3: what the liquid holds, in a
        scene with solutions (none: water); its painted colour is then its origin's (see
        :meth:`painted`).

        The event is checked at once; the deposit is queued and made, together with the
        other queued ones of its container (one numpy pass for a tick's inflows, not one
        per event), before anything reads or changes the colour fields or the geometry. A
        transfer is made at once: it returns what a unit of the liquid it moved carried (S + 4,)
        (None for the others, and for a transfer that found its donor's field empty).

        Raises
        ------
        InflowError
            Unknown container, position outside it, negative or non-finite volume, colour
            outside [0, 1], or a malformed field; nothing changes.
        """
        c, position, weight, colour, donor = self._checked_inflow(event, donor_name, solutes)
        if c.surface is None:
            c.pending.append((position, weight, colour, donor))
        elif donor is None:
            self._queued.append((c, position, weight, colour))
        else:  # a transfer reads the fields
            self.flush()
            return self._deposit(c, position, weight, colour, donor)
        return None

    def check_inflow(self, event: InflowEvent) -> None:
        """InflowError, with the reason, if :meth:`inflow` would refuse ``event``; nothing changes."""
        self._checked_inflow(event, None, None)

    def painted(self, event: InflowEvent) -> np.ndarray:
        """The painted colour (4,) of an event's liquid in a scene with solutions: a solution
        faucet's is white, a container's (a pour) its average painted colour, any other the
        event's colour (``nodes/chem/cells.py`` gives the rule)."""
        faucet = next((f for f in self.scene.faucets if f.name == event.origin), None)
        if faucet is not None:
            return np.asarray(WHITE if faucet.solution else faucet.colour, dtype=np.float64)
        if (c := self._containers.get(event.origin)) is not None:
            if c.surface is not None and (held := c.surface.field.totals())[0] > 0:
                return np.clip(held[1] / held[0], 0.0, 1.0)
            return np.asarray(WHITE if c.spec.solution else c.spec.colour, dtype=np.float64)
        return np.asarray(event.colour, dtype=np.float64)

    def flush(self) -> None:
        """Make the queued deposits now (see :meth:`inflow`), one batch per container; they
        are made anyway before anything reads or changes the fields or the geometry."""
        if not self._queued:
            return
        batches: dict[str, tuple] = {}
        for c, position, weight, colour in self._queued:
            batches.setdefault(c.spec.name, (c, []))[1].append((position, weight, colour))
        self._queued = []
        for c, rows in batches.values():
            positions = np.array([r[0] for r in rows])  # (n, 3)
            weights = np.array([r[1] for r in rows])  # (n,)
            colours = np.array([r[2] for r in rows])  # (n, S + 4)
            side = self._side(c)  # before the deposit: a new buffer starts from the totals
            c.surface.field.deposit_many(c.surface.cells_of(positions), weights, colours)
            if side is not None:
                side.deposit_many(positions, weights, colours)
            self._deposit_volume(c, positions, weights, colours)

    def outflow(self, name: str, volume: float, position=None) -> np.ndarray:
        """Remove ``volume`` (m^3) from a container; return what a unit of the liquid that left
        carried (S + 4,): its solutes, then its colour (the colour (4,) alone in a scene with
        no solutions).

        With ``position`` (3,) the liquid leaves at the local colour there (the outflow
        point F); without, at the average colour. Asking for more than it holds empties it.
        """
        self.flush()
        c = self._container(name, InflowError)
        volume = number(volume, f"outflow from {name!r}: volume", InflowError)
        if volume < 0:
            raise InflowError(f"outflow from {name!r}: volume: must be >= 0 (got {volume})")
        if position is not None:
            position = vector(position, 3, f"outflow from {name!r}: position", InflowError)
        weight, carried = self._take(c, volume * self.per_m3, position)
        return carried / weight if weight > 0 else np.zeros(len(carried))

    def swell(self, name: str, volume: float, carried=None) -> None:
        """Add ``volume`` (m^3) that came with no inflow event at the middle of the surface,
        carrying ``carried`` (S + 4,) (solutes then colour, see ``field.py``), by default the
        container's own average, so that its weight stays N times its volume. Nothing before
        its first geometry (filled from the volume then)."""
        self.flush()
        c = self._container(name, InflowError)
        if c.surface is None or c.centre is None:
            return
        if carried is None:
            sums = c.surface.field.amounts()
            carried = np.clip(sums[1:] / sums[0], 0, None) if sums[0] > 0 else self._initial(c)
        middle = np.array([c.centre[0], c.level_y, c.centre[2]])
        self._deposit(c, middle, volume * self.per_m3, carried, None)

    def recolour(self, event: InflowEvent, volume: float, solutes=None) -> None:
        """``volume`` (m^3) of the event's container takes the event's liquid (its colour and
        ``solutes``, as :meth:`inflow`'s): it leaves at the average and comes back as the
        event's, at the middle of the surface. InflowError for a malformed event; nothing changes."""
        c, _, _, carried, _ = self._checked_inflow(event, None, solutes)
        self.outflow(c.spec.name, volume)
        self.swell(c.spec.name, volume, carried)

    def empty(self, name: str) -> bool:
        """Take out what colour is left in a container whose liquid is all gone; return
        whether any was. Only round-off is left there: a cup that passes a stream on keeps
        a trace of the float32 rounding of every mask change and diffusion substep."""
        self.flush()
        c = self._container(name, InflowError)
        if c.surface is None or c.surface.field.version == c.dry_version:
            return False  # (an empty cup's field is not summed again every tick)
        held = c.surface.field.totals()[0] > 0 or (c.side is not None and c.side.field.totals()[0] > 0)
        self._take(c, math.inf, None)  # the round-off owed to the field goes too
        c.dry_version = c.surface.field.version
        return held

    # -- tick ---------------------------------------------------------------------------
    def dprime(self, dt: float) -> float:
        """D' = D dt / d^2 for a tick of ``dt`` seconds."""
        return self.diffusion * dt / self.spacing**2

    def step(self, dt: float) -> int:
        """Diffuse every surface grid and DCS buffer by one tick; return the substeps done
        (0 when every field is at rest). The side colour of a container in :attr:`unseen`
        waits: diffusing it is about half the work of a lab drawn without side colour."""
        self.flush()
        dt = number(dt, "step: dt", ValueError)
        if dt < 0:
            raise ValueError(f"step: dt: must be >= 0 (got {dt})")
        dprime = self.dprime(dt)
        work = 0
        for name, c in self._containers.items():
            if c.surface is None:
                continue
            work += c.surface.field.step(dprime)
            if name in self.unseen:
                continue
            side = self._side(c)
            if side is not None:
                work += side.field.step(dprime)
            if c.volume is not None:
                work += c.volume.step(self.diffusion * dt / self.voxel**2)
        return work

    # -- outputs ------------------------------------------------------------------------
    def surface(self, name: str) -> SurfaceColour | None:
        """The top layer for ``/colour/surface/NAME``: origin (3,) (the grid's min-x, level,
        min-z corner), spacing, rgba (ny, nx, 4) float32, mask (ny, nx) bool; None before the
        container's first geometry."""
        self.flush()
        s = self._container(name, KeyError).surface
        if s is None:
            return None
        rgba, mask = self._reuse(("surface", name), s.field, lambda f: (self._image(f, name), _frozen(f.mask.copy())))
        return SurfaceColour(origin=s.origin.copy(), spacing=s.spacing, rgba=rgba, mask=mask)

    def side(self, name: str) -> SideColour | None:
        """The DCS buffer for ``/colour/side/NAME`` (see
        :meth:`~liquidlab.nodes.colour.side.SideBuffer.state`), or None when none is
        computed (no viewer, opaque container, ``sides = false``, no front face)."""
        self.flush()
        side = self._side(self._container(name, KeyError))
        if side is None:
            return None
        return side.state(rgba=self._reuse(("side", name), side.field, lambda f: self._image(f, name + "/side")))

    def volume(self, name: str) -> VolumeColour | None:
        """The liquid body's voxels for ``/colour/volume/NAME`` (body frame), cropped to the
        active ones' bounding box (its corner the message's origin); None without a volume
        field (not in volume mode, opaque, or before the container's first pose)."""
        self.flush()
        v = self._container(name, KeyError).volume
        if v is None:
            return None
        return self._reuse(("volume", name), v, lambda f: self._voxels(f, name))

    def _voxels(self, v: VolumeField, name: str) -> VolumeColour:
        """:meth:`volume` made: in a scene with solutions each wet voxel's colour is its
        chemistry's times its paint (solved where it moved)."""
        box = v.box()
        if self.chem is None:
            rgba = v.rgba(box)
        else:
            wet = v.u[0][box] > 0
            rgba = np.zeros(wet.shape + (4,), dtype=np.uint8)
            rgba[wet] = colour_bytes(self.chem.colours(v.carried(box)[wet], key=name + "/volume", wet=wet)[0])
        corner = v.origin + v.spacing * np.array([box[2].start, box[1].start, box[0].start])
        return VolumeColour(origin=corner, spacing=v.spacing, rgba=_frozen(rgba), mask=_frozen(v.mask[box].copy()))

    def summary(self) -> list[ContainerColour]:
        """Per container: name, average [4], weight (particle units), pigment [4].

        In a scene with solutions ``pigment`` is the painted pigment and ``average`` the colour
        the container's liquid would show mixed (its chemistry's times its paint)."""
        self.flush()
        out = []
        for name, c in self._containers.items():
            if c.surface is None:
                weight = float(c.spec.volume_ml) * self.per_m3 / ML_PER_M3
                sums = np.concatenate([[weight], weight * self._initial(c)])
            else:
                sums = self._reuse(("totals", name), c.surface.field, ColourField.amounts)
            weight, pigment = float(sums[0]), sums[-4:]
            average = sums[1:] / weight if weight > 0 else np.zeros(len(sums) - 1)
            if self.chem is not None and weight > 0:
                average = self.chem.colours(average[None], key=name + "/average")[0][0]
            out.append(ContainerColour(name=name, average=np.clip(average[-4:], 0, 1), weight=weight, pigment=pigment))
        return out

    def ph_range(self, name: str) -> tuple[float, float] | None:
        """(lowest, highest) pH over the wet cells of a container's surface layer, in a scene
        with solutions; None before its first geometry or while it is dry."""
        self.flush()
        c = self._container(name, KeyError)
        if self.chem is None or c.surface is None:
            return None
        ph = self._cells(c.surface.field, name)[2]
        return (float(ph.min()), float(ph.max())) if len(ph) else None

    def ph(self, name: str) -> np.ndarray | None:
        """pH (ny, nx) of each wet cell of a container's surface layer (NaN elsewhere), in a
        scene with solutions; None before its first geometry."""
        self.flush()
        c = self._container(name, KeyError)
        if self.chem is None or c.surface is None:
            return None
        wet, _, ph = self._cells(c.surface.field, name)
        out = np.full(wet.shape, np.nan)
        out[wet] = ph
        return out

    def fields(self, name: str) -> dict:
        """The colour fields of a container (for tests and benchmarks): ``surface`` and
        ``side`` (:class:`~liquidlab.nodes.colour.field.ColourField` or None), and ``volume``
        (:class:`~liquidlab.nodes.colour.volume.VolumeField`) in volume mode."""
        self.flush()
        c = self._container(name, KeyError)
        side = self._side(c)
        found = dict(surface=None if c.surface is None else c.surface.field, side=None if side is None else side.field)
        return found if c.volume is None else found | {"volume": c.volume}

    # -- internals ----------------------------------------------------------------------
    def _image(self, f: ColourField, key: str) -> np.ndarray:
        """Layer 0's RGBA (ny, nx, 4) float32, read-only: the field's colour, or in a scene with
        solutions each wet cell's chemistry colour times its paint (dry active cells show the
        field's average, as :meth:`ColourField.rgba` does)."""
        if self.chem is None:
            return _frozen(f.rgba(0))
        wet, rgba, _ = self._cells(f, key)
        out = np.zeros(f.mask.shape + (4,), dtype=np.float32)
        out[wet] = rgba
        dry = f.mask & ~wet
        if dry.any() and (sums := f.amounts())[0] > 0:
            out[dry] = self.chem.colours((sums[1:] / sums[0])[None], key=key + "/dry")[0][0]
        return _frozen(out)

    def _cells(self, f: ColourField, key: str) -> tuple:
        """(wet cells (ny, nx) bool, their RGBA (w, 4), pH (w,)) of layer 0 of a field
        carrying solutes; solved again only where a cell changed, once per field version (the
        image, the pH range and the pH grid of a tick share it), and with every other field
        asked for before that changed since: a tick's images are solved in one pass."""
        assert self.chem is not None
        hit = self._reused.get(("cells", key))
        if hit is None or hit[0] is not f or hit[1] != f.version:
            fields = {key: f} | self._changed_cells()
            found = {k: grid.carried(0) for k, grid in fields.items()}
            answers = self.chem.colours_of([(carried, k, wet) for k, (wet, carried) in found.items()])
            for (k, grid), (wet, _), answer in zip(fields.items(), found.values(), answers):
                self._reused[("cells", k)] = (grid, grid.version, (wet, *answer))
        return self._reused[("cells", key)][2]

    def _changed_cells(self) -> dict[str, ColourField]:
        """The fields whose cells were asked for before (a surface or a DCS buffer) and that
        changed since, by their :meth:`_cells` key."""
        out = {}
        for name, c in self._containers.items():
            for key, grid in ((name, c.surface), (name + "/side", c.side)):
                hit = self._reused.get(("cells", key))
                if grid is not None and hit is not None and (hit[0] is not grid.field or hit[1] != grid.field.version):
                    out[key] = grid.field
        return out

    def _initial(self, c: _Container) -> np.ndarray:
        """What a unit of a container's scene liquid carries (S + 4,): its colour, and in a
        scene with solutions its solution's solutes and white paint (see :meth:`painted`)."""
        if self.chem is None:
            return np.asarray(c.spec.colour, dtype=np.float64)
        painted = WHITE if c.spec.solution else c.spec.colour
        return self.chem.carried(self.chem.molar[c.spec.solution], painted)

    def _reuse(self, key: tuple, field: ColourField | VolumeField, compute):
        """``compute(field)``, or what it gave for the same field at the same version.

        The node publishes the summary every tick and the images at up to 60 Hz, but a
        field at rest (or not touched this tick) has not changed: its sums (a pass over the
        whole grid, ~0.1 ms for the lab's tank) and images are reused. ``version`` is bumped
        by every :class:`ColourField` method that writes the field.
        """
        hit = self._reused.get(key)
        if hit is not None and hit[0] is field and hit[1] == field.version:
            return hit[2]
        value = compute(field)
        self._reused[key] = (field, field.version, value)
        return value

    def _container(self, name, error) -> _Container:
        if not isinstance(name, str) or name not in self._containers:
            raise error(f"unknown container {name!r} (known: {', '.join(self._containers)})")
        return self._containers[name]

    def _create_surface(self, c: _Container, centre: np.ndarray, radius: float, volume, holes) -> SurfaceGrid:
        """First geometry: a uniform field of the initial liquid, then the queued inflows."""
        c.surface = SurfaceGrid(radius, self.spacing, self.layers, **self._options)
        c.surface.place(centre, c.level_y)
        mask = c.surface.mask_for(c.section, holes)
        if mask is None:  # nothing to show yet: hold the liquid in the cell under C
            mask = np.zeros((c.surface.n,) * 2, dtype=bool)
            mask[c.surface.cell_of(centre)] = True
        if volume is None:
            volume = float(c.spec.volume_ml) / ML_PER_M3
        c.surface.field.fill(mask, max(volume, 0.0) * self.per_m3, self._initial(c))
        pending, c.pending = c.pending, []
        for args in pending:
            self._deposit(c, *args)
        return c.surface

    def _deposit(self, c: _Container, position, weight: float, colour, donor) -> np.ndarray | None:
        """Deposit a checked inflow (``colour``: what a unit of it carries (S + 4,)) in the
        surface and the DCS buffer; a transfer first takes the same weight from the donor, near
        the position (at its average if ``c`` is empty), and brings what that carried. Return
        what a unit of the deposit carried (None: nothing came)."""
        assert c.surface is not None  # inflows wait in c.pending until the first geometry
        if donor is not None and donor.surface is not None:
            near = None if c.surface.field.totals()[0] <= 0 else position
            weight, carried = self._take(donor, weight, near)
            if weight <= 0:
                return None
            colour = carried / weight
        side = self._side(c)  # before the deposit: a new buffer starts from the totals
        c.surface.field.deposit(c.surface.cell_of(position), weight, colour)
        if side is not None:
            side.deposit(position, weight, colour)
        self._deposit_volume(c, np.asarray([position]), np.asarray([weight]), np.asarray([colour]))
        return colour

    def _take(self, c: _Container, weight: float, position) -> tuple[float, np.ndarray]:
        """Remove ``weight`` from a container's surface (and DCS buffer); return (weight,
        carried (S + 4,)) taken."""
        if c.surface is None:
            return 0.0, np.zeros(len(self._initial(c)))
        near = None if position is None else c.surface.cell_of(position)
        side = self._side(c)  # before the removal: a new buffer starts from the totals
        taken = c.surface.field.remove(weight, near)
        if side is not None:
            side.remove(weight, position, report=False)
        assert taken is not None  # remove() returns None only with report=False
        if c.volume is not None:
            c.volume.remove(math.inf if math.isinf(weight) else taken[0])
        return taken

    def _place_volume(self, c: _Container, solids) -> None:
        """Mask the container's volume field to its liquid at its pose and level, less the
        ``solids`` dipped into it; a new field starts uniform, holding what the surface holds."""
        assert c.surface is not None and c.pose is not None
        new = c.volume is None
        if c.volume is None:
            solutes = 0 if self.chem is None else self.chem.solutes
            c.volume = VolumeField(body_cavity(c.spec), self.voxel, solutes=solutes)
        rotation, base = c.pose
        c.volume.set_mask(c.volume.mask_for(rotation, base, c.level_y, solids))
        if new:
            sums = c.surface.field.booked()
            c.volume.fill(float(sums[0]), sums[1:] / sums[0] if sums[0] > 0 else np.zeros(len(sums) - 1))

    def _deposit_volume(self, c: _Container, positions: np.ndarray, weights: np.ndarray, carried: np.ndarray) -> None:
        """The deposits of (n, 3) world points in the volume field too, if it has one."""
        if c.volume is not None and c.pose is not None:
            rotation, base = c.pose
            c.volume.deposit_many((positions - base) @ rotation, weights, carried)  # R^T (p - base)

    def _side(self, c: _Container) -> SideBuffer | None:
        """The container's DCS buffer if one is wanted: created, filled and configured."""
        if not (
            self.sides
            and bool(c.spec.transparent)
            and self.eye is not None
            and c.faces is not None
            and c.surface is not None
        ):
            c.side = None
            return None
        if c.side is None:
            c.side = SideBuffer(c.surface.radius, self.spacing, self.layers, **self._side_options)
            sums = c.surface.field.amounts()
            c.side.fill(float(sums[0]), sums[1:] / sums[0] if sums[0] > 0 else np.zeros(len(sums) - 1))
            c.side_ready = False
        if not c.side_ready:
            c.side_valid = c.side.configure(c.centre, c.level_y, self.eye, c.faces, c.normals)
            c.side_ready = True
        return c.side if c.side_valid else None

    def _checked_inflow(self, event: InflowEvent, donor_name: str | None, solutes):
        """Validate an inflow event; return (container, position, weight, carried (S + 4,),
        donor)."""
        c = self._container(event.container, InflowError)
        where = f"inflow into {event.container!r}"
        position = vector(event.position, 3, f"{where}: position", InflowError)
        volume = number(event.volume, f"{where}: volume", InflowError)
        if volume < 0:
            raise InflowError(f"{where}: volume: must be >= 0 (got {volume})")
        colour = vector(event.colour, 4, f"{where}: colour", InflowError)
        channels = colour.tolist()  # four numbers: Python's min/max beat numpy's
        if min(channels) < 0 or max(channels) > 1:
            raise InflowError(f"{where}: colour: components must lie in [0, 1] (got {colour.tolist()})")
        colour = _opaque_if_rounded(colour)
        if self.chem is not None:
            molar = np.zeros(self.chem.solutes) if solutes is None else solutes
            colour = self.chem.carried(molar, self.painted(event))
        donor = None
        if donor_name is not None:
            donor = self._container(donor_name, InflowError)
            if donor is c:
                raise InflowError(f"{where}: from: a container cannot transfer into itself")
        if c.surface is not None:
            self._check_inside(c, position, where)
        return c, position, volume * self.per_m3, colour, donor

    def _check_inside(self, c: _Container, p: np.ndarray, where: str) -> None:
        """Reject a point outside the container's enclosing sphere or away from where liquid
        can reach its surface, with a tolerance of two cells for landing points on the rim.

        Liquid can reach the surface from anywhere over the cavity: a transfer arrives at the
        donor's outflow point F, on its rim (``nodes/liquid/dipping.py``), and a flared cup's
        mouth is wider than its section at a low level (by 9 mm in the demo recording), so a
        point outside the section but inside the cavity's outline seen from above (when the
        cavity is known) is accepted: it runs down to the surface and is deposited at the
        active cell nearest to it (:meth:`ColourField.deposit`), so no pigment is lost.
        """
        assert c.surface is not None and c.centre is not None  # checked once there is a geometry
        slack = 2.0 * self.spacing
        x, y, z = p.tolist()  # Python floats: cheaper than numpy scalars here
        distance = math.dist((x, y, z), c.centre.tolist())
        if distance > c.surface.radius + slack:
            raise InflowError(
                f"{where}: position: {p.tolist()} is outside the container "
                f"({distance:.4g} m from its centre, radius {c.surface.radius:.4g} m)"
            )
        if c.outline is None and len(c.section):
            c.outline = Outline(c.section[:, [0, 2]])
        if c.outline is None or (gap := c.outline.distance(x, z)) <= slack:
            return
        if c.footprint is None and c.cavity is not None:
            hull = convex_hull(c.cavity[:, [0, 2]])
            c.footprint = Outline(hull) if len(hull) >= 3 else None  # an Outline of less is everywhere
        if c.footprint is not None and c.footprint.distance(x, z) <= slack:
            return
        raise InflowError(f"{where}: position: {p.tolist()} is {gap:.4g} m outside the liquid surface")


def _opaque_if_rounded(colour: np.ndarray) -> np.ndarray:
    """``colour`` (4,), or a copy with an alpha within :data:`ALPHA_ROUNDING` below 1 set to 1
    (a copy: ``colour`` may be the caller's own array, which :func:`vector` does not copy)."""
    if 1.0 - ALPHA_ROUNDING <= colour[3] < 1.0:
        colour = colour.copy()
        colour[3] = 1.0
    return colour


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only: it is handed out again while its field is unchanged."""
    a.flags.writeable = False
    return a
