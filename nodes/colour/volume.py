"""A container's liquid body as a voxel colour field, right from any viewpoint (DESIGN 4.3).

The grid covers the cavity's bounding box in the container's body frame, spacing h: voxel
(k, j, i) is the cube centred at ``origin + h * (i + 0.5, j + 0.5, k + 0.5)`` (body x, y, z),
and arrays are (..., nz, ny, nx) in C order, a 3-D texture's (r, t, s). The active voxels are
those whose centre lies inside the cavity and below the level, a plane of the body frame
once the container tilts; with too little liquid to cover a voxel centre, the lowest voxel.

The state is a :class:`~liquidlab.nodes.colour.field.ColourField`'s, one dimension up:
``u`` (1 + S + 4, nz, ny, nx) float64 holds the weight P, the S solutes and the pigment
Q = P * C of each voxel; inactive voxels hold zero. Every operation conserves the totals
exactly (to round-off) but the deposit and the removal, which add and take what they are
given. Diffusion is the surface's (``diffusion.py``: the no-flux Laplacian over the active
voxels, FTCS substeps or LOD, positive for every D'), with D' = D dt / h^2.

Landing rule: liquid falling into the body carries its dye in as a plume. An inflow's weight
and what it carries are spread evenly over the vertical line (world vertical) from its
landing point down :data:`PLUNGE_M` or to the bottom: the voxels the line crosses, each
sample counted in the voxel it falls in, samples outside the active voxels given to the
others (to the active voxel nearest the landing point when none is active).
"""

from __future__ import annotations

import math

import numpy as np

from liquidlab.nodes.colour.diffusion import Diffuser
from liquidlab.nodes.colour.field import COLOUR, to_nearest
from liquidlab.nodes.world.geometry import Polyhedron, planes

#: m: how deep a falling stream carries its dye (a 1 cm stream from 30 cm plunges about this)
PLUNGE_M = 0.02
CHECK_EVERY = 8  # diffusing ticks between two rest checks
NEAR_MARGIN = 3  # voxels around a mask change searched for the nearest active voxel


class VolumeField:
    """The colour of one container's liquid body.

    Parameters
    ----------
    cavity : Polyhedron
        The container's cavity in its body frame (``geometry.cavity``).
    spacing : float
        h, the voxel size (m).
    solutes : int, default: 0
        S, the solutes carried before the colour.
    method : str, default: "auto"
        Diffusion method (``diffusion.METHODS``).
    flat_tol : float, default: 1e-4
        The field is at rest, and diffuses no more until something comes, when every active
        voxel's colour and solutes per weight are within this of the body's average.
    """

    def __init__(self, cavity: Polyhedron, spacing: float, solutes: int = 0, method: str = "auto", flat_tol=1e-4):
        lo, hi = cavity.vertices.min(axis=0), cavity.vertices.max(axis=0)
        counts = np.maximum(1, np.ceil((hi - lo) / spacing - 1e-9)).astype(int)  # (nx, ny, nz)
        self.origin, self.spacing = lo.astype(np.float64), float(spacing)
        self.shape = (int(counts[2]), int(counts[1]), int(counts[0]))  # (nz, ny, nx)
        #: voxel centres along body x, y, z: (nx,), (ny,), (nz,) m
        self.axes = [lo[a] + (np.arange(counts[a]) + 0.5) * spacing for a in range(3)]
        normals, offsets = planes(cavity)
        slack = 1e-9 * max(1.0, float(np.abs(cavity.vertices).max()))
        self.inside = np.ones(self.shape, dtype=bool)
        for n, d in zip(normals, offsets):
            self.inside &= self._along(n) <= d + slack
        self.u = np.zeros((1 + int(solutes) + COLOUR,) + self.shape)
        self.mask = np.zeros(self.shape, dtype=bool)
        self.method, self.flat_tol = method, float(flat_tol)
        self.resting = True
        # While Q_A (the last quantity) equals P bit for bit, it is copied, not diffused (as
        # ColourField does): every operation here does the same to both but a deposit of a
        # translucent colour, which ends it.
        self.opaque = True
        self.version = 0  # bumped by every change of ``u`` or the mask
        self.substeps = 0
        self.up = np.array([0.0, 1.0, 0.0])  # the world's up in the body frame
        self._heights = self._along(self.up)  # (nz, ny, nx) m along ``up``
        self._diffuser: Diffuser | None = None
        self._since_check = 0
        self._probe = 0  # the last deposit's voxel (flat index), for _surely_mixing
        self._box: tuple[slice, slice, slice] | None = None  # box() of the mask, made again as it changes

    def _along(self, direction) -> np.ndarray:
        """Each voxel centre's coordinate along ``direction`` (3,) (nz, ny, nx) m."""
        x, y, z = self.axes
        return direction[0] * x[None, None, :] + direction[1] * y[None, :, None] + direction[2] * z[:, None, None]

    def __getstate__(self) -> dict:
        """For a snapshot: the diffuser is a cache, made again at the next step."""
        return {**self.__dict__, "_diffuser": None}

    # -- geometry -----------------------------------------------------------------------
    def mask_for(self, rotation: np.ndarray, base: np.ndarray, level_y: float, solids=()) -> np.ndarray:
        """The active voxels (nz, ny, nx) for a pose (body-to-world ``rotation`` (3, 3) and
        ``base`` (3,) m) and the world level (m), less those inside ``solids`` (world
        Polyhedra: containers dipped into this one, DESIGN 3.6)."""
        rotation = np.asarray(rotation, dtype=np.float64)
        up = rotation[1]  # R^T (0, 1, 0): the world's up, in the body
        if not np.array_equal(up, self.up):
            self.up, self._heights = up.copy(), self._along(up)
        mask = self.inside & (self._heights <= level_y - float(base[1]))
        for solid in solids:
            self._cut(mask, solid, rotation, np.asarray(base, dtype=np.float64))
        if not mask.any() and self.inside.any():  # a film of liquid: the lowest voxel holds it
            lowest = np.argmin(np.where(self.inside, self._heights, np.inf))
            mask.flat[lowest] = True
        return mask

    def _cut(self, mask: np.ndarray, solid: Polyhedron, rotation: np.ndarray, base: np.ndarray) -> None:
        """Clear the voxels of ``mask`` whose centre lies inside ``solid`` (world), testing only
        those of its bounding box."""
        corners = (solid.vertices - base) @ rotation  # R^T (v - base): body frame
        lo = np.floor((corners.min(axis=0) - self.origin) / self.spacing).astype(int)
        hi = np.ceil((corners.max(axis=0) - self.origin) / self.spacing).astype(int)
        lo, hi = np.maximum(lo, 0), np.minimum(hi, self.shape[::-1])
        if (hi <= lo).any():
            return
        box = (slice(lo[2], hi[2]), slice(lo[1], hi[1]), slice(lo[0], hi[0]))
        x, y, z = (a[lo[k] : hi[k]] for k, a in enumerate(self.axes))
        normals, offsets = planes(solid)
        inside = np.ones(mask[box].shape, dtype=bool)
        for n, d in zip(normals @ rotation, offsets - normals @ base):  # the planes in the body frame
            inside &= n[0] * x[None, None, :] + n[1] * y[None, :, None] + n[2] * z[:, None, None] <= d
        mask[box] &= ~inside

    def set_mask(self, mask: np.ndarray) -> bool:
        """Change the active voxels, conserving every total exactly (as
        :meth:`ColourField.set_mask`: voxels that join take an equal share of their nearest
        old active voxel, those that leave give all they hold to their nearest new one);
        return whether it changed."""
        if np.array_equal(mask, self.mask):
            return False
        flat = self.u.reshape(len(self.u), -1)
        old = self.mask
        if old.any() and mask.any():
            join = mask & ~old
            if join.any():
                receivers, donors = self._nearest(join, old)
                shares = np.bincount(donors, minlength=old.size) + 1
                flat[:, receivers] = flat[:, donors] / shares[donors]
                unique = np.unique(donors)
                flat[:, unique] /= shares[unique]
            leave = old & ~mask
            if leave.any():
                sources, targets = self._nearest(leave, mask)
                moved = flat[:, sources].copy()
                flat[:, sources] = 0.0
                for q in range(len(flat)):
                    flat[q] += np.bincount(targets, moved[q], minlength=flat.shape[1])
        self.mask = mask.copy()
        self._diffuser, self._box = None, None
        self._wake()
        return True

    def _nearest(self, cells: np.ndarray, within: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``to_nearest(cells, within)``, flat indices into the whole grid, over the box of
        ``cells`` grown by `NEAR_MARGIN`, or the whole grid when that box holds none of
        ``within``: the distance transform of the whole grid costs tens of ms, and a level
        moving by a voxel changes one layer. The voxels that join and those that leave each
        have their own box: a dipped cup's hole and the level's layer together would span half
        a tank."""
        box = _grown(np.nonzero(cells), NEAR_MARGIN, self.shape)
        if not within[box].any():
            return to_nearest(cells, within)
        start, inner = np.array([b.start for b in box]), within[box].shape
        found = to_nearest(cells[box], within[box])
        whole = (np.array(np.unravel_index(f, inner)) + start[:, None] for f in found)
        return tuple(np.ravel_multi_index(tuple(w), self.shape) for w in whole)  # type: ignore[return-value]

    # -- exchange -----------------------------------------------------------------------
    def fill(self, weight: float, carried) -> None:
        """A uniform state over the active voxels: P = ``weight`` / voxels, each carried
        quantity P times ``carried`` (S + 4,)."""
        cells = int(self.mask.sum())
        values = (weight / cells if cells else 0.0) * np.concatenate([[1.0], np.asarray(carried, dtype=np.float64)])
        self.u[...] = values[:, None, None, None] * self.mask
        self.opaque = bool(values[-1] == values[0])
        self.resting = True
        self.version += 1

    def deposit_many(self, points: np.ndarray, weights: np.ndarray, carried: np.ndarray) -> None:
        """Add ``weights`` (n,) carrying ``carried`` (n, S + 4) at landing points (n, 3)
        (body frame, m), each spread down its plume (see the module docstring)."""
        if not self.mask.any() or len(points) == 0:
            return
        self.opaque &= bool((carried[:, -1] == 1.0).all())
        samples = max(1, math.ceil(PLUNGE_M / self.spacing))
        depths = (np.arange(samples) + 0.5) * (PLUNGE_M / samples)
        line = points[:, None, :] - depths[None, :, None] * self.up  # (n, m, 3)
        index = np.floor((line - self.origin) / self.spacing).astype(int)
        inside = ((index >= 0) & (index < np.array(self.shape[::-1]))).all(axis=2)
        flat = np.zeros(inside.shape, dtype=np.intp)
        ix, iy, iz = (index[..., a][inside] for a in range(3))
        flat[inside] = np.ravel_multi_index((iz, iy, ix), self.shape)
        active = inside.copy()
        active[inside] = self.mask.reshape(-1)[flat[inside]]
        for row in np.flatnonzero(~active.any(axis=1)):  # no sample in the liquid: its nearest voxel
            flat[row, 0], active[row, 0] = self._nearest_active(points[row]), True
        share = active / active.sum(axis=1, keepdims=True)  # (n, m): each event's weight, spread
        amounts = weights[:, None] * np.column_stack([np.ones(len(weights)), carried])  # (n, Q)
        cells = flat[active]
        self._probe = int(cells[-1])
        per_sample = (share[..., None] * amounts[:, None, :])[active]  # (k, Q)
        touched, which = np.unique(cells, return_inverse=True)  # summed per voxel, then added once
        target = self.u.reshape(len(self.u), -1)
        for q in range(len(self.u)):
            target[q, touched] += np.bincount(which, per_sample[:, q], minlength=len(touched))
        self._wake()

    def _nearest_active(self, point: np.ndarray) -> int:
        """Flat index of the active voxel whose centre is nearest to ``point`` (3,) (body, m)."""
        k, j, i = np.nonzero(self.mask)
        x, y, z = self.axes
        d2 = (x[i] - point[0]) ** 2 + (y[j] - point[1]) ** 2 + (z[k] - point[2]) ** 2
        best = int(np.argmin(d2))
        return int(np.ravel_multi_index((k[best], j[best], i[best]), self.shape))

    def remove(self, weight: float) -> None:
        """Take ``weight`` (all there is at most) at the body's average composition: every voxel
        gives the same fraction of what it holds, so the plume's shape stays."""
        total = float(self.u[0].sum())
        if total <= 0 or weight <= 0:
            return
        if weight >= total:
            self.u[...] = 0.0
        else:
            self.u *= 1.0 - weight / total
        self.version += 1

    def totals(self) -> np.ndarray:
        """Totals of every quantity (Q,): P, the solutes, then the pigment; float64."""
        return self.u.reshape(len(self.u), -1).sum(axis=1)

    # -- diffusion ----------------------------------------------------------------------
    def step(self, dprime: float) -> int:
        """Diffuse one tick of D' = D dt / h^2 over the active voxels (nothing at rest); the
        substeps done. The work covers the active voxels' box only: above the level and beside a
        narrow body, nothing moves."""
        box = self.box()
        if self.resting or box[0].start == box[0].stop:
            return 0
        if self._diffuser is None:
            self._diffuser = Diffuser(self.mask[box], len(self.u), box[0].stop - box[0].start, self.u.dtype)
        n = self._diffuser.step(self.u[(slice(len(self.u) - self.opaque), *box)], dprime, self.method)
        if self.opaque:
            self.u[(-1, *box)] = self.u[(0, *box)]
        self.substeps += n
        self.version += 1
        self._since_check += 1
        if self._since_check >= CHECK_EVERY:
            self._since_check = 0
            self.resting = self.is_flat()
        return n

    def is_flat(self) -> bool:
        """Whether every active voxel holding liquid carries, per weight, what the body's average
        does, within ``flat_tol``. A body still mixing (the usual case) is usually found out
        by a few voxels first (:meth:`_surely_mixing`), not a pass over all of them."""
        return not self._surely_mixing() and self._flat_everywhere()

    def _surely_mixing(self) -> bool:
        """Whether two of the last deposit's voxel and the first and last active one differ
        in what they carry per weight by more than 2 ``flat_tol``: then one of them is more
        than ``flat_tol`` from the average, whatever it is."""
        mask = self.mask.reshape(-1)
        if not mask.any():
            return False
        samples = np.array([self._probe, np.argmax(mask), mask.size - 1 - np.argmax(mask[::-1])])
        flat = self.u.reshape(len(self.u), -1)[:, samples]
        wet = (flat[0] > 0) & self.mask.reshape(-1)[samples]
        if np.count_nonzero(wet) < 2:
            return False
        held = flat[1:, wet] / flat[0, wet]  # (Q - 1, w)
        return bool((held.max(axis=1) - held.min(axis=1)).max() > 2 * self.flat_tol)

    def _flat_everywhere(self) -> bool:
        """:meth:`is_flat` by the pass over every active voxel."""
        p = self.u[0][self.mask]
        if not (p > 0).any():
            return True
        held = self.u[1:][:, self.mask][:, p > 0] / p[p > 0]  # (Q - 1, k)
        average = self.totals()[1:] / float(p.sum())
        return bool(np.abs(held - average[:, None]).max() <= self.flat_tol)

    def _wake(self) -> None:
        self.resting = False
        self._since_check = 0
        self.version += 1

    # -- outputs ------------------------------------------------------------------------
    def carried(self, box: tuple = (slice(None),) * 3, last: int = 0) -> np.ndarray:
        """What a unit of each voxel's weight carries (nz, ny, nx, S + 4), over ``box`` (z, y, x
        slices) only if given, its ``last`` quantities only if given; zero where dry."""
        u = self.u[(slice(None), *box)]
        p = u[0]
        quantities = u[-last:] if last else u[1:]  # (last or Q - 1, nz, ny, nx)
        with np.errstate(divide="ignore", invalid="ignore"):
            per = np.where(p > 0, quantities / p, 0.0)
        return per.transpose(1, 2, 3, 0)

    def box(self) -> tuple[slice, slice, slice]:
        """The active voxels' bounding box (z, y, x slices); empty slices when none is active."""
        if self._box is None:
            found = np.nonzero(self.mask)
            if not found[0].size:
                self._box = (slice(0, 0),) * 3
            else:
                z, y, x = (slice(int(a.min()), int(a.max()) + 1) for a in found)
                self._box = z, y, x
        return self._box

    def rgba(self, box: tuple = (slice(None),) * 3) -> np.ndarray:
        """Each voxel's colour (nz, ny, nx, 4) as uint8 (x 255, rounded), over ``box`` only if
        given; zero where dry: what :func:`colour_bytes` makes of :meth:`carried`, a channel at a
        time into the bytes (a fourth of the passes and none of the float copies: a body's
        image, 200,000 voxels, is sent 60 times a second)."""
        u = self.u[(slice(None), *box)]
        with np.errstate(divide="ignore"):
            per_weight = np.where(u[0] > 0, 255.0 / u[0], 0.0)
        out = np.empty(u.shape[1:] + (COLOUR,), dtype=np.uint8)
        for channel, q in enumerate(u[-COLOUR:]):
            out[..., channel] = np.clip(q * per_weight, 0.0, 255.0) + 0.5  # truncating x + 0.5 rounds x >= 0
        return out


def _grown(found, margin: int, shape) -> tuple[slice, ...]:
    """The box (slices) of the indices ``found`` (one array per axis), grown by ``margin``
    voxels and cut to ``shape``."""
    return tuple(slice(max(int(a.min()) - margin, 0), min(int(a.max()) + 1 + margin, n)) for a, n in zip(found, shape))


def colour_bytes(rgba: np.ndarray) -> np.ndarray:
    """Colours (..., 4) in [0, 1] (clipped) as uint8, x 255 rounded: what a volume message
    holds (C order whatever the layout of ``rgba``)."""
    scaled = np.clip(rgba, 0.0, 1.0) * 255.0 + 0.5
    return scaled.astype(np.uint8, order="C")  # truncating x + 0.5 rounds x >= 0
