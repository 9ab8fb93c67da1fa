"""The renderer's camera: an orbiting, zooming perspective view (pure numpy)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from liquidlab.nodes.world.checks import vector

# Keep the eye off the poles, where the view's up vector would flip.
_MAX_ELEVATION = np.radians(89.0)


@dataclass
class Camera:
    """A perspective camera looking from `eye` at `target`.

    Parameters
    ----------
    eye, target, up : array_like, shape (3,)
        World positions of the eye and of the point looked at (m), and the up direction.
    fov_deg : float
        Vertical field of view in degrees.
    near, far : float
        Clipping distances (m).
    """

    eye: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.5, 0.95]))
    target: np.ndarray = field(default_factory=lambda: np.array([0.05, 0.22, 0.0]))
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov_deg: float = 45.0
    near: float = 0.01
    far: float = 50.0
    _matrix: tuple = field(default=(None, None), init=False, repr=False, compare=False)  # (key, matrix)

    def __post_init__(self) -> None:
        self.eye = vector(self.eye, 3, "camera eye")
        self.target = vector(self.target, 3, "camera target")
        self.up = vector(self.up, 3, "camera up")
        if np.allclose(self.eye, self.target):
            raise ValueError("camera eye: must differ from the target")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"camera fov_deg: must lie in (0, 180), got {self.fov_deg}")

    def view(self) -> np.ndarray:
        """The world-to-eye matrix, shape (4, 4) (row-major, acting on column vectors)."""
        f = self.target - self.eye
        f /= np.linalg.norm(f)
        s = np.cross(f, self.up)
        if np.linalg.norm(s) < 1e-9:  # looking along up: any side vector will do
            s = np.cross(f, [1.0, 0.0, 0.0] if abs(f[0]) < 0.9 else [0.0, 0.0, 1.0])
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        m = np.identity(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ self.eye
        return m

    def projection(self, aspect: float) -> np.ndarray:
        """The perspective matrix for a width/height `aspect`, shape (4, 4)."""
        t = 1.0 / np.tan(np.radians(self.fov_deg) / 2.0)
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = t / aspect, t
        m[2, 2], m[2, 3] = (f + n) / (n - f), 2.0 * f * n / (n - f)
        m[3, 2] = -1.0
        return m

    def matrix(self, aspect: float) -> np.ndarray:
        """World to clip space, projection @ view, shape (4, 4); made again only when the view
        or ``aspect`` changed (every frame asks, the view rarely moves, and making it takes a
        dozen small numpy calls)."""
        key = (self.eye.tobytes(), self.target.tobytes(), self.up.tobytes(), self.fov_deg, self.near, self.far, aspect)
        if self._matrix[0] != key:
            self._matrix = key, self.projection(aspect) @ self.view()
        return self._matrix[1].copy()

    def view_fields(self, width: int, height: int) -> dict:
        """The fields of a `/render/view` message for a viewport of width x height pixels."""
        return {
            "eye": self.eye.tolist(),
            "target": self.target.tolist(),
            "up": self.up.tolist(),
            "fov_deg": float(self.fov_deg),
            "width": int(width),
            "height": int(height),
        }

    def project(self, points, width: int, height: int) -> np.ndarray:
        """Pixel positions of world points, shape (N, 2): x right, y down from the top-left."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        clip = np.c_[p, np.ones(len(p))] @ self.matrix(width / height).T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.c_[(ndc[:, 0] + 1.0) * width / 2.0, (1.0 - ndc[:, 1]) * height / 2.0]

    def orbit(self, d_azimuth: float, d_elevation: float) -> None:
        """Turn the eye about the target: azimuth about `up`, elevation towards it (radians)."""
        up = self.up / np.linalg.norm(self.up)
        r = self.eye - self.target
        dist = np.linalg.norm(r)
        elevation = np.arcsin(np.clip(np.dot(r, up) / dist, -1.0, 1.0))
        flat = r - np.dot(r, up) * up
        if np.linalg.norm(flat) < 1e-12:
            flat = np.cross(up, [1.0, 0.0, 0.0])
        flat /= np.linalg.norm(flat)
        side = np.cross(up, flat)
        azimuth_dir = np.cos(d_azimuth) * flat + np.sin(d_azimuth) * side
        el = np.clip(elevation + d_elevation, -_MAX_ELEVATION, _MAX_ELEVATION)
        self.eye = self.target + dist * (np.cos(el) * azimuth_dir + np.sin(el) * up)

    def zoom(self, factor: float, min_distance: float = 0.05, max_distance: float = 20.0) -> None:
        """Scale the eye's distance to the target by `factor` (< 1 moves closer), clamped."""
        if not np.isfinite(factor) or factor <= 0.0:
            raise ValueError(f"camera zoom: factor must be a positive number, got {factor}")
        r = self.eye - self.target
        dist = np.clip(np.linalg.norm(r) * factor, min_distance, max_distance)
        self.eye = self.target + r / np.linalg.norm(r) * dist
