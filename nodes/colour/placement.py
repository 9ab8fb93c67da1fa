"""Where the colour grids lie: the liquid's container states turned into the colour model's inputs.

Pure (numpy and the liquid's geometry): for each container it computes the cavity in the world
frame, its cross-section at the level (the surface grid's mask), the holes cut by a container
dipped into it (its outer cross-section, DESIGN 3.6) and the liquid body's side faces (the DCS
buffer). A container whose pose and level did not change costs nothing.
"""

from __future__ import annotations

import numpy as np

from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.side import liquid_side_faces
from liquidlab.nodes.liquid import geometry as geo


class ContainerGeometry:
    """Per-container geometry of a scene, recomputed only when a container moves or its level changes."""

    def __init__(self, scene):
        self.specs = {c.name: c for c in scene.containers}
        self.cavities = {n: geo.cavity(s) for n, s in self.specs.items()}
        self.outers = {n: geo.outer(s) for n, s in self.specs.items()}
        self.radius = {n: geo.enclosing_sphere(s)[1] for n, s in self.specs.items()}
        self._last: dict[str, tuple] = {}

    def update(self, model: ColourModel, states: dict) -> bool:
        """Feed this tick's states (name -> ContainerState) to the model; ValueError if malformed.

        Returns whether any container's geometry changed.
        """
        changed = False
        for name, state in states.items():
            if name not in self.specs:
                raise ValueError(f"/liquid/containers: unknown container {name!r}")
            holes = self._holes(name, state, states)
            key = (tuple(state.base), tuple(state.orientation), state.level_y,
                   tuple(map(tuple, (h.ravel() for h in holes))))
            if self._last.get(name) == key:
                continue
            self._last[name] = key
            changed = True
            world = geo.transformed(self.cavities[name], geo.quat_to_matrix(state.orientation), state.base)
            level = state.level_y if state.volume > 0 else float(world.vertices[:, 1].min())
            # volume: a colour node that starts (or restarts) mid-run begins from what the
            # container holds now, not from the scene's initial volume
            model.update_container(name, geo.section(world, level), level, state.centre, self.radius[name],
                                   holes=holes, volume=state.volume)
            body = geo.clip_below(world, level) if state.volume > 0 else None
            if body is None or len(body.faces) < 2:
                model.set_side_faces(name, None, None)
            else:
                model.set_side_faces(name, *liquid_side_faces(body))
        return changed

    def _holes(self, name: str, state, states: dict) -> list[np.ndarray]:
        """Outer cross-sections, at this container's level, of containers dipped into it."""
        holes = []
        for other, s in states.items():
            if s.dipped_in == name and other in self.outers:
                outer = geo.transformed(self.outers[other], geo.quat_to_matrix(s.orientation), s.base)
                ring = geo.section(outer, state.level_y)
                if len(ring) >= 3:
                    holes.append(ring)
        return holes

    @staticmethod
    def donor(event: dict, states: dict) -> str | None:
        """The container a `transfer` inflow came from: the one it is dipped in, or the one dipped into it."""
        target = states.get(event["container"])
        if target is not None and target.dipped_in:
            return target.dipped_in
        for name, s in states.items():
            if s.dipped_in == event["container"]:
                return name
        return None
