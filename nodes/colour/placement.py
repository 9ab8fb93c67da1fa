"""Where the colour grids lie: the liquid's container states turned into the colour model's inputs.

Pure (numpy and the liquid's geometry): for each container it computes the cavity in the world
frame, its cross-section at the level (the surface grid's mask), the holes cut by a container
dipped into it (its outer cross-section, DESIGN 3.6) and the liquid body's side faces (the DCS
buffer: the geometry's ``side_faces_below``, whose clip is kept per vertex pattern, so a cup
filling in place only computes the cut points). A container whose pose and level
did not change costs nothing; one whose level alone changed keeps its world cavity.
"""

from __future__ import annotations

import numpy as np

from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.side import face_normals
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import quat_to_matrix


class ContainerGeometry:
    """Per-container geometry of a scene, recomputed only when a container moves or its level changes."""

    def __init__(self, scene):
        self._shape({c.name: c for c in scene.containers})
        self._last: dict[str, tuple] = {}  # name -> the key of what the model was last given

    def _shape(self, specs: dict) -> None:
        """What the containers' specs fix: their solids (body frame) and enclosing radii."""
        self.specs = specs
        self.cavities = {n: geo.cavity(s) for n, s in specs.items()}
        self.outers = {n: geo.outer(s) for n, s in specs.items()}
        self.radius = {n: geo.enclosing_sphere(s)[1] for n, s in specs.items()}
        self._world: dict[tuple, tuple] = {}  # (solid, name) -> (pose, it in the world frame)

    def __getstate__(self) -> dict:
        """For a snapshot: the solids are made again from the specs, and the world frame's
        solids by the next tick that needs them; pickled, their arrays and clip caches cost
        most of the colour node's save. What the model was last given is kept with the model."""
        return {"specs": self.specs, "_last": self._last}

    def __setstate__(self, state: dict) -> None:
        self._shape(state["specs"])
        self._last = state["_last"]

    def update(self, model: ColourModel, states: dict) -> bool:
        """Feed this tick's states (name -> ContainerState) to the model; ValueError if malformed.

        Returns whether any container's geometry changed.
        """
        changed = False
        for name, state in states.items():
            if name not in self.specs:
                raise ValueError(f"/liquid/containers: unknown container {name!r}")
            holes, solids = self._holes(name, state, states)
            key = (
                tuple(state.base),
                tuple(state.orientation),
                state.level_y,
                tuple(map(tuple, (h.ravel() for h in holes))),
            )
            if self._last.get(name) == key:
                continue
            self._last[name] = key
            changed = True
            world = self._placed(name, state)
            level = state.level_y if state.volume > 0 else float(world.vertices[:, 1].min())
            # volume: a colour node that starts (or restarts) mid-run begins from what the
            # container holds now, not from the scene's initial volume
            model.update_container(
                name,
                geo.section(world, level),
                level,
                state.centre,
                self.radius[name],
                holes=holes,
                volume=state.volume,
                cavity=world.vertices,
                pose=(quat_to_matrix(state.orientation), state.base),
                solids=solids,
            )
            model.set_side_faces(name, *self._side_faces(world, level, state.volume))
        return changed

    @staticmethod
    def _side_faces(world: geo.Polyhedron, level: float, volume: float) -> tuple:
        """The liquid body's side faces (k, 3) (world, m) and their unit normals (F, 3); (None,
        None) when the container is empty or the body has fewer than two faces."""
        if not volume > 0:  # (NaN too, as before)
            return None, None
        faces = geo.side_faces_below(world, level)
        return (None, None) if faces is None else (faces, face_normals(faces))

    def _placed(self, name: str, state, solid: str = "cavity") -> geo.Polyhedron:
        """A container's cavity (or ``solid="outer"``, its outer solid) in the world frame,
        kept while its pose holds: a cup filling in place, or still in the tank it cuts."""
        pose = (tuple(state.base), tuple(state.orientation))
        kept = self._world.get((solid, name))
        if kept is None or kept[0] != pose:
            local = (self.cavities if solid == "cavity" else self.outers)[name]
            world = geo.transformed(local, quat_to_matrix(state.orientation), state.base)
            self._world[(solid, name)] = kept = (pose, world)
        return kept[1]

    def _holes(self, name: str, state, states: dict) -> tuple[list[np.ndarray], list[geo.Polyhedron]]:
        """Outer cross-sections, at this container's level, of containers dipped into it, and
        their outer solids (world)."""
        holes, solids = [], []
        for other, s in states.items():
            if s.dipped_in == name and other in self.outers:
                solids.append(self._placed(other, s, "outer"))
                ring = geo.section(solids[-1], state.level_y)
                if len(ring) >= 3:
                    holes.append(ring)
        return holes, solids

    @staticmethod
    def donor(container: str, states: dict) -> str | None:
        """The container a `transfer` inflow into `container` came from: the one it is dipped
        in, or the one dipped into it."""
        target = states.get(container)
        if target is not None and target.dipped_in:
            return target.dipped_in
        for name, s in states.items():
            if s.dipped_in == container:
                return name
        return None
