"""Weight P and pigment Q on one layered colour grid: deposits, removal, re-masking, rest.

The state is one array ``u`` of shape (5, L, ny, nx): ``u[0]`` is the weight P (liquid in
particle units) and ``u[1:5]`` the pigment Q = P * C per RGBA channel. Layer 0 is the one
shown (the liquid surface, or the DCS buffer's front). Inactive cells hold zero. Every
operation here conserves the totals of P and Q exactly (to round-off) except the explicit
deposit and removal, which report what they added or took.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from liquidlab.nodes.colour.diffusion import METHODS, Diffuser

FIELDS = 5   # P, then Q for R, G, B, A


class ColourField:
    """Colour state of one grid (a surface grid or a DCS buffer).

    Parameters
    ----------
    shape : tuple of int
        (ny, nx), cells.
    layers : int
        Stacked layers L (>= 1).
    dtype : numpy dtype, default: float32
        Storage and diffusion dtype. float32 conserves to about 1e-8 relative over 1e4
        ticks (see the tests); float64 to about 1e-13.
    method : str, default: "auto"
        Diffusion method, one of :data:`~liquidlab.nodes.colour.diffusion.METHODS`.
    flat_tol : float, default: 1e-4
        The field is at rest when every cell's colour is within ``flat_tol`` (per RGBA
        channel, colour units) of its connected region's average colour. Diffusion keeps
        every colour inside the range of the current colours, so a field at rest can
        never drift visibly; it stays at rest until a deposit or a local removal.
    check_every : int, default: 8
        Diffusing ticks between two rest checks (a check costs about one FTCS substep).
    """

    def __init__(self, shape, layers: int, dtype=np.float32, method: str = "auto",
                 flat_tol: float = 1e-4, check_every: int = 8):
        if method not in METHODS:
            raise ValueError(f"colour field: unknown method {method!r}; expected one of {METHODS}")
        self.u = np.zeros((FIELDS, layers) + tuple(shape), dtype=dtype)
        self.mask = np.zeros(shape, dtype=bool)
        self.method = method
        self.flat_tol = float(flat_tol)
        self.check_every = int(check_every)
        self.resting = True
        # While every colour that came in was opaque (A = 1), Q_A equals P bit for bit (the
        # same operations on the same numbers), so it is copied instead of diffused: 1/5 less.
        self.opaque = True
        self.substeps = 0          # diffusion substeps done (work counter)
        self.ticks_diffused = 0    # ticks on which diffusion ran
        self._since_check = 0
        self._set_mask_state(self.mask)

    # -- state --------------------------------------------------------------------------
    def fill(self, mask: np.ndarray, weight: float, colour) -> None:
        """Set the mask and a uniform state: P = weight / active cells, Q = P * colour.

        Raises
        ------
        ValueError
            If ``weight`` > 0 and ``mask`` has no active cell.
        """
        mask = np.asarray(mask, dtype=bool)
        cells = int(mask.sum()) * self.u.shape[1]
        if weight > 0 and cells == 0:
            raise ValueError("colour field: cannot place liquid on a grid with no active cell")
        self._set_mask_state(mask)
        per_cell = weight / cells if cells else 0.0
        values = per_cell * np.concatenate([[1.0], np.asarray(colour, dtype=np.float64)])
        self.u[...] = values[:, None, None, None] * mask
        self.opaque = bool(values[4] == values[0])
        self.resting = True

    def totals(self) -> tuple[float, np.ndarray]:
        """(total weight, total pigment (4,)), summed in float64."""
        sums = self.u.sum(axis=(1, 2, 3), dtype=np.float64)
        return float(sums[0]), sums[1:]

    def average(self) -> np.ndarray:
        """Average colour (4,) = total Q / total P; zeros for an empty field."""
        weight, pigment = self.totals()
        return pigment / weight if weight > 0 else np.zeros(4)

    def rgba(self, layer: int = 0) -> np.ndarray:
        """Colour C = Q / P of one layer, shape (ny, nx, 4), float32, clipped to [0, 1].

        Inactive cells are 0; active cells with no weight show the average colour.
        """
        p = self.u[0, layer]
        with np.errstate(divide="ignore", invalid="ignore"):
            c = self.u[1:, layer] / p
        c = np.where(p > 0, c, self.average()[:, None, None])
        c = np.where(self.mask, np.clip(c, 0.0, 1.0), 0.0)
        return np.ascontiguousarray(np.moveaxis(c, 0, -1), dtype=np.float32)

    # -- mask ---------------------------------------------------------------------------
    def set_mask(self, mask: np.ndarray) -> bool:
        """Change the active cells, conserving P and Q exactly; return whether it changed.

        Cells that join take an equal share of their nearest old active cell (the donor
        keeps one share, so colours are copied, not mixed); cells that leave add all they
        hold to their nearest new active cell. A mask with no active cell is refused
        (the old one is kept) while the field holds liquid.
        """
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != self.mask.shape:
            raise ValueError(f"colour field: mask shape {mask.shape} != grid {self.mask.shape}")
        if np.array_equal(mask, self.mask):
            return False
        if not mask.any() and self.totals()[0] > 0:
            return False
        old = self.mask
        flat = self.u.reshape(FIELDS, self.u.shape[1], -1)
        if old.any():
            join = mask & ~old
            if join.any():
                self._share(flat, old, join)
            leave = old & ~mask
            if leave.any():
                self._merge(flat, mask, leave)
        self._set_mask_state(mask)
        return True

    def nearest_active(self, cell) -> tuple[int, int]:
        """The active cell nearest to ``cell`` = (row, column); ``cell`` itself if active."""
        ny, nx = self.mask.shape
        j, i = min(max(int(cell[0]), 0), ny - 1), min(max(int(cell[1]), 0), nx - 1)
        if self.mask[j, i] or not self._active.size:
            return j, i
        d2 = ((self._active - (j, i)) ** 2).sum(axis=1)
        return tuple(int(v) for v in self._active[np.argmin(d2)])

    # -- exchange -----------------------------------------------------------------------
    def deposit(self, cell, weight: float, colour, layer: int = 0) -> None:
        """Add ``weight`` of ``colour`` (4,) at the active cell nearest to ``cell``.

        P += weight and Q += weight * colour in that cell of ``layer``. A grid with no
        active cell activates ``cell`` first.
        """
        if weight <= 0:
            return
        if not self.mask.any():
            single = np.zeros_like(self.mask)
            single[self.nearest_active(cell)] = True
            self.set_mask(single)
        j, i = self.nearest_active(cell)
        colour = np.asarray(colour, dtype=np.float64)
        self.opaque = self.opaque and colour[3] == 1.0
        self.u[0, layer, j, i] += weight
        self.u[1:, layer, j, i] += weight * colour
        self._wake()

    def remove(self, weight: float, near=None) -> tuple[float, np.ndarray]:
        """Take out ``weight`` of P with the matching Q; return (weight, pigment (4,)) taken.

        With ``near`` = None every cell gives the same fraction (the liquid leaves at the
        average colour and no cell's colour changes). With ``near`` = (row, column) whole
        columns are taken in order of distance from it, the last one in part, so the
        liquid leaves at the local colour. Asking for more than the field holds empties it.
        """
        total, pigment = self.totals()
        if weight <= 0 or total <= 0:
            return 0.0, np.zeros(4)
        if weight >= total:
            self.u[...] = 0
        elif near is None:
            # Subtract the fraction rather than scale by (1 - f): in float32 the rounding of
            # 1 - f is a fixed relative error of the removed amount, the same every time.
            self.u -= self.u * np.float64(weight / total)
        else:
            self._remove_near(weight, near)
            self._wake()
        # What left is what the totals lost (float64 sums of the stored values), so the
        # books balance exactly whatever the rounding of the stored dtype.
        after, after_pigment = self.totals()
        return total - after, pigment - after_pigment

    # -- diffusion ----------------------------------------------------------------------
    def step(self, dprime: float, method: str | None = None) -> int:
        """Diffuse one tick of D' unless at rest; return the substeps done."""
        if self.resting or dprime == 0:
            return 0
        u = self.u[:4] if self.opaque else self.u
        n = self._diffuser.step(u, dprime, method or self.method)
        if (method or self.method) == "seed_side":
            u *= self.mask        # the literal stencil also writes into inactive cells
        if self.opaque:
            self.u[4] = self.u[0]
        self.substeps += n
        self.ticks_diffused += 1
        self._since_check += 1
        if self._since_check >= self.check_every:
            self._since_check = 0
            self.resting = self.is_flat()
        return n

    def is_flat(self) -> bool:
        """Whether every cell's colour is within ``flat_tol`` of its region's average."""
        labels = self._labels
        count = int(labels.max()) + 1
        p = self.u[0].sum(axis=0, dtype=np.float64).ravel()
        q = self.u[1:].sum(axis=1, dtype=np.float64).reshape(4, -1)
        region_p = np.bincount(labels.ravel(), p, count)
        region_q = np.stack([np.bincount(labels.ravel(), qc, count) for qc in q])
        with np.errstate(divide="ignore", invalid="ignore"):
            colour = np.where(region_p > 0, region_q / region_p, 0.0)[:, labels]   # (4, ny, nx)
        deviation = np.abs(self.u[1:] - colour[:, None] * self.u[0])
        return bool(np.all(deviation <= self.flat_tol * self.u[0]))

    # -- internals ----------------------------------------------------------------------
    def _set_mask_state(self, mask: np.ndarray) -> None:
        self.mask = mask.copy()
        self._active = np.argwhere(mask)
        self._labels = ndimage.label(mask)[0]
        self._diffuser = Diffuser(mask, FIELDS, self.u.shape[1], self.u.dtype)

    def _wake(self) -> None:
        self.resting = False
        self._since_check = 0

    def _share(self, flat: np.ndarray, old: np.ndarray, join: np.ndarray) -> None:
        nx = old.shape[1]
        nearest = ndimage.distance_transform_edt(~old, return_distances=False, return_indices=True)
        rows, cols = np.nonzero(join)
        receivers = rows * nx + cols
        donors = nearest[0][rows, cols] * nx + nearest[1][rows, cols]
        shares = np.bincount(donors, minlength=old.size) + 1
        flat[:, :, receivers] = flat[:, :, donors] / shares[donors]
        unique = np.unique(donors)
        flat[:, :, unique] /= shares[unique]

    def _merge(self, flat: np.ndarray, mask: np.ndarray, leave: np.ndarray) -> None:
        nx = mask.shape[1]
        nearest = ndimage.distance_transform_edt(~mask, return_distances=False, return_indices=True)
        rows, cols = np.nonzero(leave)
        sources = rows * nx + cols
        targets = nearest[0][rows, cols] * nx + nearest[1][rows, cols]
        moved = flat[:, :, sources].copy()
        flat[:, :, sources] = 0
        np.add.at(flat, (slice(None), slice(None), targets), moved)

    def _remove_near(self, weight: float, near) -> None:
        columns = self.u[0].sum(axis=0, dtype=np.float64)[tuple(self._active.T)]
        d2 = ((self._active - np.asarray(near, dtype=np.float64)) ** 2).sum(axis=1)
        order = np.argsort(d2, kind="stable")
        cumulative = np.cumsum(columns[order])
        k = int(np.searchsorted(cumulative, weight))      # columns order[:k] go whole
        whole = self._active[order[:k]]
        self.u[:, :, whole[:, 0], whole[:, 1]] = 0
        if k < order.size:
            j, i = self._active[order[k]]
            left = weight - (cumulative[k - 1] if k else 0.0)
            self.u[:, :, j, i] -= self.u[:, :, j, i] * np.float64(left / columns[order[k]])
