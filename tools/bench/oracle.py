"""Independent oracles for the benchmarks and tests: volumes by convex hulls (scipy's qhull),
no clipping code of the model."""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.spatial import ConvexHull


def hull_volume_below(poly, y: float) -> float:
    """Volume (m^3) of the convex polyhedron ``poly`` below Y = y: the convex hull of its
    vertices below y and its edges' crossings of the plane (0 below its lowest point)."""
    V = poly.vertices
    if y <= V[:, 1].min() + 1e-12:
        return 0.0
    pts = [V[V[:, 1] <= y]]
    for i, j in poly.edges:
        a, b = V[i], V[j]
        if (a[1] - y) * (b[1] - y) < 0:
            pts.append((a + (y - a[1]) / (b[1] - a[1]) * (b - a))[None])
    return ConvexHull(np.concatenate(pts)).volume


def host_level(volume: float, host, displacing=(), submerged=()) -> float:
    """The level y (m) at which the host's cavity, less the ``displacing`` solids and plus the
    ``submerged`` cavities above their outflow heights ([(cavity, F_y)]), holds ``volume``
    (m^3), by Brent's method. Each displacing solid must lie inside the host's cavity."""

    def liquid(y: float) -> float:
        v = hull_volume_below(host, y) - sum(hull_volume_below(s, y) for s in displacing)
        v += sum(hull_volume_below(c, y) - hull_volume_below(c, f) for c, f in submerged if y > f)
        return v - volume

    ys = host.vertices[:, 1]
    return brentq(liquid, ys.min() + 1e-9, ys.max(), xtol=1e-15, rtol=1e-15)
