"""Input checks of the colour model: errors that name the field and the reason."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError


class InflowError(ValueError):
    """A rejected inflow or outflow: names the container or field and the reason."""


class GeometryError(ValueError):
    """Bad container geometry, view or side faces: names the container and field."""


class Outline:
    """A polygon (K, 2) in (x, z) prepared for distance queries (inflow checks, many a tick)."""

    def __init__(self, polygon: np.ndarray):
        self.a = polygon
        self.ab = np.roll(polygon, -1, axis=0) - polygon
        self.ab2 = np.maximum(np.einsum("ij,ij->i", self.ab, self.ab), 1e-300)
        self.centre = polygon.mean(axis=0) if len(polygon) else np.zeros(2)
        self._cx, self._cz = (float(c) for c in self.centre)  # Python floats: see distance()
        # A disc about an inside point that touches no edge is inside: a quick accept.
        self.safe2 = 0.0
        if len(polygon) >= 3 and self._inside(self.centre):
            self.safe2 = self._edge_distance(self.centre) ** 2

    def distance(self, x: float, z: float) -> float:
        """Distance (m) from (x, z) to the polygon; 0 inside (even-odd rule)."""
        if len(self.a) < 3:
            return 0.0
        # In Python floats: numpy scalar arithmetic costs about ten times as much, and this
        # quick accept is what most inflow checks come to.
        dx, dz = float(x) - self._cx, float(z) - self._cz
        if dx * dx + dz * dz < self.safe2:
            return 0.0
        p = np.array([x, z])
        return 0.0 if self._inside(p) else self._edge_distance(p)

    def _inside(self, p: np.ndarray) -> bool:
        a, b = self.a, self.a + self.ab
        crossing = (a[:, 1] <= p[1]) != (b[:, 1] <= p[1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x = a[:, 0] + (p[1] - a[:, 1]) / self.ab[:, 1] * self.ab[:, 0]
        return bool(np.count_nonzero(crossing & (x > p[0])) % 2)

    def _edge_distance(self, p: np.ndarray) -> float:
        t = np.clip(np.einsum("ij,ij->i", p - self.a, self.ab) / self.ab2, 0.0, 1.0)
        return float(np.min(np.linalg.norm(self.a + t[:, None] * self.ab - p, axis=1)))


def points(value, what: str, error) -> np.ndarray:
    """Finite points, shape (K, 3) float64 ((0, 3) when empty), or ``error`` naming ``what``."""
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{what}: expected a (K, 3) array of points") from None
    if v.size == 0:
        return np.zeros((0, 3))
    if v.ndim != 2 or v.shape[1] != 3:
        raise error(f"{what}: expected shape (K, 3), got {v.shape}")
    if not np.isfinite(v).all():
        raise error(f"{what}: must be finite")
    return v


def convex_hull(xz: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of points (n, 2), counter-clockwise (scipy's Qhull, as the liquid's
    geometry uses it); (0, 2) when the points span no area.

    A convex cavity's outline seen from above (the inflow check's footprint).
    """
    pts = np.asarray(xz, dtype=np.float64).reshape(-1, 2)
    try:
        return pts[ConvexHull(pts).vertices]  # in 2-D, Qhull lists them counter-clockwise
    except (QhullError, ValueError):
        return np.zeros((0, 2))
