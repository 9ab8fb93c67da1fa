"""The surface grid of one container: a horizontal 2r x 2r grid under C, masked by the section.

The grid is n x n cells, n = max(2, ceil(2r / d)); cell (row j, column i) has its centre at
``origin + ((i + 0.5) d, 0, (j + 0.5) d)``: columns run along world +x, rows along world
+z, and ``origin`` is the grid's (min x, level, min z) corner, so that C's (x, z) lies at
the centre of the grid. This is the ripple grid's convention (``nodes/liquid/ripples.py``),
so the two grids coincide cell for cell. The grid moves with C and keeps its contents in
its cells (the liquid moves with the container).
"""

from __future__ import annotations

import math

import numpy as np

from liquidlab.nodes.colour.field import ColourField


def inside_polygon(points_x: np.ndarray, points_z: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test of grid points against a polygon in the (x, z) plane.

    Parameters
    ----------
    points_x : ndarray, shape (nx,)
        Column x coordinates (m).
    points_z : ndarray, shape (ny,)
        Row z coordinates (m).
    polygon : ndarray, shape (K, 2)
        Vertices (x, z) in order (either orientation), K >= 3.

    Returns
    -------
    ndarray of bool, shape (ny, nx)
        True where (points_x[i], points_z[j]) is inside.
    """
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    z = points_z[:, None]
    # Half-open rule in z, so a vertex on a row is counted once.
    crosses = (a[:, 1] <= z) != (b[:, 1] <= z)  # (ny, K)
    with np.errstate(divide="ignore", invalid="ignore"):  # level edges: never crossed
        t = (z - a[:, 1]) / (b[:, 1] - a[:, 1])
        x_cross = np.where(crosses, a[:, 0] + t * (b[:, 0] - a[:, 0]), -np.inf)  # (ny, K)
    count = (x_cross[:, None, :] > points_x[None, :, None]).sum(axis=2)
    return count % 2 == 1


def _span(centres: np.ndarray, coords: np.ndarray) -> slice:
    """The cells (a slice of the sorted ``centres``) whose centre lies in [min, max] of ``coords``."""
    return slice(
        int(np.searchsorted(centres, coords.min(), side="left")),
        int(np.searchsorted(centres, coords.max(), side="right")),
    )


class SurfaceGrid:
    """Colour state and geometry of one container's surface.

    Parameters
    ----------
    radius : float
        r, the radius of the cavity's enclosing sphere (m); the grid is 2r x 2r.
    spacing : float
        d, the cell size (m).
    layers : int
        Stacked layers (layer 0 is the surface).
    **field_options
        Passed to :class:`~liquidlab.nodes.colour.field.ColourField` (dtype, method, ...).
    """

    def __init__(self, radius: float, spacing: float, layers: int, **field_options):
        self.radius = float(radius)
        self.spacing = float(spacing)
        self.n = max(2, math.ceil(2.0 * self.radius / self.spacing))
        self.field = ColourField((self.n, self.n), layers, **field_options)
        self.origin = np.zeros(3)
        self._key: tuple | None = None

    def place(self, centre: np.ndarray, level_y: float) -> None:
        """Centre the grid under ``centre`` (3,) with its cells at height ``level_y``."""
        half = 0.5 * self.n * self.spacing
        self.origin = np.array([centre[0] - half, level_y, centre[2] - half], dtype=np.float64)

    def cell_of(self, point) -> tuple[int, int]:
        """(row, column) of the cell containing the horizontal position of ``point`` (3,),
        clipped to the grid."""
        i = math.floor((point[0] - self.origin[0]) / self.spacing)
        j = math.floor((point[2] - self.origin[2]) / self.spacing)
        return min(max(j, 0), self.n - 1), min(max(i, 0), self.n - 1)

    def cells_of(self, points: np.ndarray) -> np.ndarray:
        """:meth:`cell_of` of many points (n, 3) at once: (row, column) pairs, shape (n, 2)."""
        i = np.floor((points[:, 0] - self.origin[0]) / self.spacing)
        j = np.floor((points[:, 2] - self.origin[2]) / self.spacing)
        return np.minimum(np.maximum(np.column_stack([j, i]), 0), self.n - 1).astype(int)

    def mask_for(self, section: np.ndarray, holes=()) -> np.ndarray | None:
        """Active cells for a cross-section polygon and holes, at the current placement.

        Cells whose centre lies inside ``section`` and outside every hole are active. If
        the holes cover every such cell they are ignored; if the section covers no cell
        centre (a sliver), the cell nearest to its centroid is used.

        Parameters
        ----------
        section : ndarray, shape (K, 3)
            The cross-section at the level, world coordinates (y is ignored).
        holes : sequence of ndarray, shape (K_h, 3)
            Outer cross-sections of other containers cutting this surface.

        Returns
        -------
        ndarray of bool, shape (n, n), or None for an empty section (K < 3).
        """
        if len(section) < 3:
            return None
        centres = self.spacing * (np.arange(self.n) + 0.5)
        xs, zs = self.origin[0] + centres, self.origin[2] + centres
        polygon = np.asarray(section)[:, [0, 2]]
        # Only the cells under the section's bounding box can be inside it (the test is the
        # same per cell): a moving cup is re-masked every tick.
        box = _span(xs, polygon[:, 0]), _span(zs, polygon[:, 1])
        inside = np.zeros((self.n, self.n), dtype=bool)
        mask = inside.copy()
        sub_x, sub_z = xs[box[0]], zs[box[1]]
        inside[box[1], box[0]] = inside_polygon(sub_x, sub_z, polygon)
        mask[box[1], box[0]] = inside[box[1], box[0]]
        for hole in holes:
            if len(hole) >= 3:
                mask[box[1], box[0]] &= ~inside_polygon(sub_x, sub_z, np.asarray(hole)[:, [0, 2]])
        if not mask.any():
            mask = inside
        if not mask.any():
            mask[self.cell_of(np.mean(section, axis=0))] = True
        return mask

    def update(self, section: np.ndarray, level_y: float, centre: np.ndarray, holes=()) -> bool:
        """Move the grid and re-mask it (conserving P and Q); return whether the mask changed.

        The mask is recomputed only when the horizontal geometry (section, centre and
        holes in x, z) changed since the last call; an empty section keeps the old mask.
        """
        self.place(centre, level_y)
        key = (
            np.asarray(section)[:, [0, 2]].tobytes(),
            float(centre[0]),
            float(centre[2]),
            tuple(np.asarray(h)[:, [0, 2]].tobytes() for h in holes),
        )
        if key == self._key:
            return False
        self._key = key
        mask = self.mask_for(section, holes)
        return mask is not None and self.field.set_mask(mask)
