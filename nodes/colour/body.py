"""The liquid body's side faces from the cavity and the level, without building the body.

The colour model needs, of the liquid body ``geo.clip_below(cavity, level)``, only its side
faces' vertices (``side.liquid_side_faces``). While a cup fills, the level changes every tick
and clipping (a Python loop over every face edge, then a new ``Polyhedron`` with its fan
triangulation and edge list) cost ~0.45 ms a tick. But which faces survive, in what vertex
order, and which edges are cut depend only on each vertex's side of the plane (below, on, or
above it, with the clip's own tolerance): that *pattern* changes only when the level passes a
vertex. So the clip's bookkeeping is done once per pattern (a :class:`_Recipe`) and each tick
only computes the cut points, with the same floating-point operations as
``nodes/liquid/geometry.py``'s ``clip_halfspace`` (so the faces are bit for bit the same:
``tests/nodes/colour/test_body.py`` checks it against the clip).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liquidlab.nodes.liquid import geometry as geo

#: ``clip_halfspace``'s relative tolerance (a vertex within it of the plane is on it): the
#: pattern must classify vertices as the clip does.
EPS = geo.PLANE_EPS
UP = np.array([0.0, 1.0, 0.0])
MAX_RECIPES = 256          # patterns kept per container (a long run of random tilts)


@dataclass(frozen=True)
class _Recipe:
    """What clipping does for one pattern: ``cut`` (m, 2) the edges (i, j) cut, each in the
    order the clip first meets it (its cut point is interpolated from V[i]); ``faces`` the side
    faces as indices into the vertices followed by the cut points; ``empty`` when there is
    no body or it has fewer than two faces (``placement`` then clears the side buffer)."""
    cut: np.ndarray
    faces: tuple
    empty: bool


class SideFaces:
    """Side faces of the liquid body below a level, of one container's (world) cavity."""

    def __init__(self):
        self._recipes: dict[bytes, _Recipe] = {}
        self._tol: tuple = (None, 0.0)           # (vertices, the clip's tolerance for them)

    def __call__(self, world: geo.Polyhedron, level: float) -> list[np.ndarray] | None:
        """The side faces (k, 3) (world, m) of ``clip_below(world, level)``, in its order, as
        ``side.liquid_side_faces`` gives them; None when that body has fewer than two faces."""
        V = world.vertices
        s = V @ UP - level                       # as clip_halfspace computes it
        tol = self._tolerance(V)
        pattern = (s > tol).view(np.int8) - (s < -tol).view(np.int8)
        key = pattern.tobytes()
        recipe = self._recipes.get(key)
        if recipe is None:
            if len(self._recipes) >= MAX_RECIPES:
                self._recipes.clear()
            recipe = self._recipes[key] = _recipe(world, pattern.tolist())
        if recipe.empty:
            return None
        if len(recipe.cut):
            i, j = recipe.cut[:, 0], recipe.cut[:, 1]
            t = s[i] / (s[i] - s[j])
            V = np.concatenate([V, V[i] + t[:, None] * (V[j] - V[i])])
        return [V[f] for f in recipe.faces]

    def _tolerance(self, V: np.ndarray) -> float:
        """``clip_halfspace``'s tolerance for these vertices, kept while the pose holds."""
        if self._tol[0] is not V:
            self._tol = (V, EPS * max(np.ptp(V, axis=0).max() if len(V) else 0.0, 1e-300))
        return self._tol[1]


def _recipe(world: geo.Polyhedron, side: list[int]) -> _Recipe:
    """The clip of ``world`` for a pattern (per vertex: -1 below, 0 on, 1 above the plane),
    following ``clip_halfspace`` step by step, without the coordinates."""
    if max(side, default=0) <= 0:                # nothing above: the body is the cavity
        faces = tuple(f for k, f in enumerate(world.faces) if k not in (world.cap, world.mouth))
        return _Recipe(np.zeros((0, 2), np.intp), faces, len(world.faces) < 2)
    if min(side) >= 0:                           # nothing below: no body
        return _Recipe(np.zeros((0, 2), np.intp), (), True)
    n = len(side)
    cut: dict[tuple[int, int], int] = {}
    order: list[tuple[int, int]] = []
    kept, on_plane, survived = [], set(), 0
    for fi, f in enumerate(world.faces):
        f = f.tolist()
        out = []
        for k, i in enumerate(f):
            j = f[(k + 1) % len(f)]
            if side[i] <= 0:
                out.append(i)
            if side[i] * side[j] < 0:            # strictly on either side: a new vertex
                key = (min(i, j), max(i, j))
                if key not in cut:
                    cut[key] = n + len(order)
                    order.append((i, j))
                out.append(cut[key])
        out = [v for k, v in enumerate(out) if v != out[k - 1]]
        if len(set(out)) >= 3:
            survived += 1
            on_plane |= {v for v in out if v >= n or side[v] == 0}
            if fi != world.mouth:
                kept.append(np.array(out, dtype=np.intp))
    on_plane |= set(cut.values())
    faces_in_body = survived + (len(on_plane) >= 3)          # the cap, when the plane cuts
    return _Recipe(np.array(order, dtype=np.intp).reshape(-1, 2), tuple(kept), faces_in_body < 2)
