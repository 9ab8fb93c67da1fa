"""Surface ripples (DESIGN 3.7): a zero-mean height field over the level of one container.

The damped wave equation in the stable v-form (v += C^2 L u; v *= 1 - gamma; u += v), with
the no-flux Laplacian L over the cells inside the liquid's cross-section and substeps keeping
C = c dt / d <= 0.7 (the CFL limit is 1/sqrt(2)). The field is kept at zero mean, so waves
never change the volume. A still surface is not stepped at all until something excites it.

A container accelerating at a (horizontal) tilts its surface towards the equilibrium slope
-a / g: the waves restore u towards that tilt instead of towards flat (L acts on u - tilt), so
the surface sloshes about it and settles on it, and a surface with no wave speed (no depth)
does not move at all.
"""

from __future__ import annotations

import math

import numpy as np

from liquidlab.messages import HeightField

COURANT = 0.7  # per substep, just below the v-form limit 1/sqrt(2) (numerics 4.1)
# m/s: ripples are short waves, slowed by dispersion to about 0.25 m/s at a 1 cm wavelength
# (numerics 4.3), far below the long-wave sqrt(g h); at 120 Hz and d = 3 mm: one substep.
MAX_SPEED = 0.25
DECAY_PER_TICK = 0.985  # amplitude kept per tick (e-folding about 0.55 s at 120 Hz)
DROP_GAIN = 0.05  # impulse height per (drop volume / cell area)
STILL_U, STILL_V = 1e-7, 1e-8  # m: below these everywhere the surface is still
CHECK_EVERY = 8  # ticks between recentring / stillness checks


class Ripples:
    """Ripples on one container's surface grid.

    The grid is ``n x n`` cells of spacing ``d`` (m) covering 2r x 2r, centred under C; cell
    (j, i) has its centre at origin + ((i + 0.5) d, 0, (j + 0.5) d): rows run along world z,
    columns along world x, ``origin`` is the grid's (min x, level, min z) corner.
    """

    def __init__(
        self, spacing: float, radius: float, dt: float, courant: float = COURANT, decay: float = DECAY_PER_TICK
    ) -> None:
        self.d = spacing
        self.courant, self.decay = courant, decay  # (the benchmark varies them; the lab does not)
        self.n = max(2, math.ceil(2 * radius / spacing))
        self.dt = dt
        self.u = np.zeros((self.n, self.n))
        self.v = np.zeros((self.n, self.n))
        self.mask = np.zeros((self.n, self.n), bool)
        self.tilt = np.zeros((self.n, self.n))  # the equilibrium surface -a.x / g, zero mean
        self._accel = (0.0, 0.0, 0.0, 0.0)  # (a_x, a_z, g, depth) it was made from
        self.origin = np.zeros(3)
        self.still = True
        self._poly_key: tuple | None = None
        self._outline: tuple | None = None  # what the mask was rasterised from
        self._section: tuple = (None, None)  # (grid and section outline, its raster)
        self._maskf = np.zeros((self.n, self.n))
        self._lap = np.zeros((0, 0))  # the work arrays of the box (set by _use_box)
        self._cells = (self._lap, self._lap)
        self._ticks = 0
        self._count = 0.0  # cells in the mask
        self._set_box(np.zeros((self.n, self.n), bool))

    def __getstate__(self) -> dict:
        """For a snapshot: the work arrays and face masks are made again from the mask and its
        box (each step overwrites the work arrays; their pads are zeros)."""
        derived = ("_maskf", "_faces", "_lap", "_cells", "_flux")
        return {k: v for k, v in self.__dict__.items() if k not in derived}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._maskf = self.mask.astype(np.float64)
        self._cells = (np.zeros((0, 0)), np.zeros((0, 0)))
        self._use_box(self._box)

    # --- the surface under the grid -------------------------------------------------------

    def set_surface(self, centre: np.ndarray, level_y: float, pose_key, polygon_fn, holes_fn=None) -> None:
        """Place the grid under C at the level; mask = cells inside the cross-section.

        ``polygon_fn()`` gives the section (K, 3), ccw from above, and ``holes_fn()`` a list of
        such polygons cut out of it (held containers standing in the liquid). They are called,
        and the mask rebuilt, only when ``pose_key`` changes or the level moved by over d/8.
        """
        half = 0.5 * self.n * self.d
        self.origin = np.array([centre[0] - half, level_y, centre[2] - half])
        key = (pose_key, round(level_y / (self.d / 8)))
        if key == self._poly_key:
            return
        self._poly_key = key
        polygon, holes = polygon_fn(), list(holes_fn()) if holes_fn else []
        # The same outlines in (x, z) over the same grid give the same mask: on vertical walls
        # (an upright prism) the section does not change with the level, so rasterising it
        # again (the costly part) is skipped; only the mean is reset, as a new mask would.
        outline = (self.origin[[0, 2]].tobytes(), *(p[:, [0, 2]].tobytes() for p in [polygon, *holes]))
        if outline == self._outline:
            self._recentre()
            return
        self._outline = outline
        c = (np.arange(self.n) + 0.5) * self.d
        x = self.origin[0] + c[None, :]
        z = self.origin[2] + c[:, None]
        # A held container moving in the liquid moves only the holes: the section's own
        # raster (the same outline over the same grid) is kept, not computed again.
        if outline[:2] != self._section[0]:
            self._section = (outline[:2], _inside(polygon, x, z))
        inside = self._section[1].copy()
        for hole in holes:
            inside &= ~_inside(hole, x, z)
        self._apply_mask(inside)

    def _apply_mask(self, mask: np.ndarray) -> None:
        """``_set_mask``, which for the same raster (a level moving up a sloping wall often
        gives it) multiplies u and v by the same 0 / 1 mask, a no-op, and recentres: only that."""
        if (mask == self.mask).all():
            self._recentre()
        else:
            self._set_mask(mask)

    def _set_mask(self, mask: np.ndarray) -> None:
        self.mask = mask
        self._maskf = mask.astype(np.float64)
        self._count = self._maskf.sum()
        self._set_box(mask)
        self.u *= self._maskf
        self.v *= self._maskf
        self.tilt = self._tilt(*self._accel)
        self._recentre()

    def _set_box(self, mask: np.ndarray) -> None:
        """Step only the mask's bounding box (at least one cell): outside it u = v = 0 and no
        face carries flux, so the rest of the grid would stay 0 anyway."""
        rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
        r0, r1 = (rows[0], rows[-1] + 1) if len(rows) else (0, 1)
        c0, c1 = (cols[0], cols[-1] + 1) if len(cols) else (0, 1)
        self._use_box((slice(r0, r1), slice(c0, c1)))

    def _use_box(self, box: tuple) -> None:
        """Step the cells ``box`` (two slices): its face masks and work arrays.

        The box (h, w) is stepped in flat contiguous copies, its rows laid end to end with one
        pad cell after each (row stride W = w + 1): a difference of neighbours along x or z is
        then one shift of a 1-D array. numpy is several times slower on the box's strided 2-D
        view than on contiguous arrays; the copies in and out cost less than that. The pad
        cells hold u = v = 0 and the faces beside them are reset to exact zeros, so each cell
        sees the fluxes of the 2-D form (whose ends are zero faces), in the same order.
        """
        self._box = box
        m = self._maskf[box]
        h, w = m.shape
        W = w + 1
        fx, fz = np.zeros((h, W)), np.zeros((h - 1, W))
        fx[:, : w - 1] = m[:, 1:] * m[:, :-1]
        fz[:, :w] = m[1:, :] * m[:-1, :]
        # faces between flat cells k and k + 1 (h W - 1,) and k and k + W ((h - 1) W,)
        self._faces = (fx.ravel()[:-1].copy(), fz.ravel())
        if self._cells[0].shape != (h, W):  # else the arrays are kept: each step overwrites
            self._lap = np.zeros(h * W)  # the Laplacian, the cells and the inner faces
            self._cells = (np.zeros((h, W)), np.zeros((h, W)))
            # padded fluxes: a zero face before the first cell and after the last (x), a
            # zero row of faces before the first row and after the last (z)
            self._flux = (np.zeros(h * W + 1), np.zeros((h + 1) * W))

    def _recentre(self) -> None:
        # u and v are kept at 0 outside the mask, so whole-array sums are sums over the liquid.
        k = self._count
        if k:
            self.u -= (self.u.sum() / k) * self._maskf
            self.v -= (self.v.sum() / k) * self._maskf

    # --- excitation -------------------------------------------------------------------------

    def excite_drops(self, points: np.ndarray, volumes: np.ndarray) -> None:
        """Zero-mean dimples where drops (world points (k, 3), volumes (k,) m^3) land."""
        if not self._count or len(points) == 0:
            return
        # the cells (column i, row j), both at once (np.minimum / np.maximum: np.clip's wrapper
        # costs more than the work here)
        ij = ((points[:, ::2] - self.origin[::2]) / self.d).astype(int)
        i, j = np.minimum(np.maximum(ij, 0), self.n - 1).T
        amp = DROP_GAIN * volumes / (self.d * self.d) * self._maskf[j, i]
        # the dimples, and their volume given back evenly over the liquid: zero mean
        self.v -= np.bincount(j * self.n + i, amp, self.n * self.n).reshape(self.n, self.n)
        self.v += (amp.sum() / self._count) * self._maskf
        self.still = False

    def set_acceleration(self, accel: np.ndarray, gravity: float, depth: float) -> None:
        """The container's acceleration (3,) m/s^2 now, and the liquid's depth (m): the surface
        tends to the slope -a_h / g, or a gentler one that keeps it within half the depth (the
        waves about it within the depth: a surface cannot dip below the bottom)."""
        a = np.asarray(accel, dtype=np.float64)[[0, 2]]
        norm = np.hypot(*a)
        if norm < 1e-3 or gravity <= 0 or depth <= 0 or not self._count:
            a, gravity, depth = np.zeros(2), 0.0, 0.0
        key = (float(a[0]), float(a[1]), float(gravity), float(depth))
        if key == self._accel:
            return
        self._accel = key
        self.tilt = self._tilt(*key)
        self.still = False

    def _tilt(self, ax: float, az: float, gravity: float, depth: float) -> np.ndarray:
        """The zero-mean equilibrium surface (n, n) of a horizontal acceleration (m/s^2) over the
        mask, at most half the depth (m) high."""
        if not gravity or not self._count:
            return np.zeros((self.n, self.n))
        c = (np.arange(self.n) - 0.5 * (self.n - 1)) * self.d
        tilt = -(ax * c[None, :] + az * c[:, None]) / gravity * self._maskf
        tilt -= (tilt.sum() / self._count) * self._maskf
        peak = np.abs(tilt).max()
        return tilt * (0.5 * depth / peak) if peak > 0.5 * depth else tilt

    def calm(self) -> None:
        """A still, flat surface: no waves, no tilt."""
        if not self.still or self._accel[2]:
            self.u[:] = 0.0
            self.v[:] = 0.0
            self.tilt[:] = 0.0
            self._accel = (0.0, 0.0, 0.0, 0.0)
            self.still = True

    # --- time stepping ------------------------------------------------------------------------

    def step(self, depth: float, gravity: float) -> int:
        """Advance one tick; returns the substeps taken (0 when still)."""
        if self.still:
            return 0
        c = min(math.sqrt(max(gravity * depth, 0.0)), MAX_SPEED)
        subs = max(1, math.ceil(c * self.dt / self.d / self.courant))
        c2 = (c * self.dt / subs / self.d) ** 2
        # each substep's update has determinant 1 - gamma: the amplitude is kept by its square
        # root, so a tick of subs substeps keeps decay ** 1 when (1 - gamma) ** (subs / 2) = decay
        gamma = 1.0 - self.decay ** (2.0 / subs)
        fx, fz = self._faces
        u, v, lap = self.u[self._box], self.v[self._box], self._lap
        tilt = self.tilt[self._box]
        uw, vw = self._cells  # (h, W): the box's cells and a pad column
        w = u.shape[1]
        W = w + 1
        uw[:, :w], vw[:, :w] = u - tilt, v  # the waves about the tilt
        uf, vf = uw.reshape(-1), vw.reshape(-1)  # views: the cells laid end to end
        px, pz = self._flux
        gx, gz = px[1:-1], pz[W:-W]  # the faces between cells (and beside the pads)
        for _ in range(subs):
            # flux form of the no-flux Laplacian: faces at the liquid's edge carry nothing
            np.subtract(uf[1:], uf[:-1], out=gx)
            gx *= fx
            gx[w - 1 :: W] = 0.0  # into and out of the pads: +0 exactly, as the
            gx[w::W] = 0.0  # 2-D form's end faces (a difference x 0 may be -0)
            np.subtract(uf[W:], uf[:-W], out=gz)
            gz *= fz
            # (in flux out of each cell, the order of the four terms as it always was)
            np.subtract(px[1:], px[:-1], out=lap)
            lap += pz[W:]
            lap -= pz[:-W]
            lap *= c2
            vf += lap
            vf *= 1.0 - gamma
            uf += vf
        u[...], v[...] = uw[:, :w] + tilt, vw[:, :w]
        # The flux form and the damping keep the mean exactly in exact arithmetic: recentring
        # and the stillness test only every few ticks remove round-off and save the work.
        self._ticks += 1
        if self._ticks % CHECK_EVERY == 0:
            self._recentre()
            if np.abs(u - tilt).max() < STILL_U and np.abs(v).max() < STILL_V:
                u[:] = tilt
                v[:] = 0.0
                self.still = True
        return subs

    @property
    def tilted(self) -> bool:
        """Whether the surface tends to a tilt (its container accelerates)."""
        return bool(self._accel[2])

    def field(self) -> HeightField | None:
        """The ``/liquid/ripples/NAME`` message, or None while the surface is still and flat."""
        if self.still and not self.tilted:
            return None
        return HeightField(origin=self.origin.copy(), spacing=self.d, heights=self.u.copy(), mask=self.mask.copy())


# m: cells farther than this outside a polygon's bounding box are outside it; far above the
# round-off of the edge test (~1e-17 m), so skipping them cannot change the mask
BOX_MARGIN = 1e-6


def _inside(polygon: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Cells (broadcast of x (1, n) and z (n, 1), m) inside a convex polygon (K, 3) ccw from
    above: a bool (n, n) array. Only the cells within the polygon's bounding box are tested."""
    inside = np.zeros(np.broadcast(x, z).shape, bool)
    if len(polygon) < 3:
        return inside
    lo, hi = polygon.min(0) - BOX_MARGIN, polygon.max(0) + BOX_MARGIN
    cols = np.flatnonzero((x[0] >= lo[0]) & (x[0] <= hi[0]))
    rows = np.flatnonzero((z[:, 0] >= lo[2]) & (z[:, 0] <= hi[2]))
    if not len(cols) or not len(rows):
        return inside
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    xb, zb = x[:, box[1]], z[box[0], :]  # (1, w), (h, 1)
    # every edge a -> b at once (K, h, w), the same arithmetic as one edge at a time; ccw from
    # above, inside is where cross_y(b - a, p - a) >= 0 for all edges
    # (p >= q rather than p - q >= 0: for finite p, q the same test, as p - q rounds to 0 only
    # when p == q, and one (K, h, w) operation fewer)
    a = polygon[:, :, None, None]  # (K, 3, 1, 1)
    ab = polygon[(np.arange(len(polygon)) + 1) % len(polygon)][:, :, None, None] - a
    inside[box] = (ab[:, 2] * (xb - a[:, 0]) >= ab[:, 0] * (zb - a[:, 2])).all(0)
    return inside
