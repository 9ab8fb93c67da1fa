"""Weight P and what the liquid carries on one layered colour grid: deposits, removal,
re-masking, rest.

The state is one array ``u`` of shape (1 + S + 4, L, ny, nx): ``u[0]`` is the weight P
(liquid in particle units), ``u[1:1 + S]`` the S solutes the liquid carries (DESIGN 9.2:
X = P * c / c_ref, c the concentration and c_ref its scale, so that X / P is of order 1 as a
colour is) and ``u[-4:]`` the pigment Q = P * C per RGBA channel. Every carried quantity is
moved as P is: a cell's "carried" vector (S + 4,) is what one unit of its weight holds,
solutes first, then the colour. A plain colour field has S = 0. Layer 0 is the one shown
(the liquid surface, or the DCS buffer's front). Inactive cells hold zero. Every operation
here conserves the totals of P and every carried quantity exactly (to round-off) except the
explicit deposit and removal, which report what they added or took.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from liquidlab.nodes.colour.diffusion import METHODS, Diffuser, choose_method, substeps_for

COLOUR = 4  # the last quantities: Q for R, G, B, A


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
    quiet_box : bool, default: True
        On a grid whose every cell is active (a DCS buffer), keep the box of rows and
        columns outside which every cell holds the same values (one per quantity, in every
        layer), and run FTCS on that box grown by the substeps only: outside it every flux
        is exactly 0, so the result is bit for bit the whole grid's (see :meth:`step`).
        False: always the whole grid (the reference the tests compare with).
    solutes : int, default: 0
        S, the solutes carried before the colour (a scene's chemistry).
    books : bool, default: True
        Keep P and Q the sums of what came in and left, whatever the rounding of the stored
        dtype (see :meth:`_store`): a container's surface. False: each deposit rounded as it
        comes, a little quicker (a DCS buffer, whose weight follows its surface's).
    """

    def __init__(
        self,
        shape,
        layers: int,
        dtype=np.float32,
        method: str = "auto",
        flat_tol: float = 1e-4,
        check_every: int = 8,
        quiet_box: bool = True,
        books: bool = True,
        solutes: int = 0,
    ):
        if method not in METHODS:
            raise ValueError(f"colour field: unknown method {method!r}; expected one of {METHODS}")
        self.u = np.zeros((1 + int(solutes) + COLOUR, layers) + tuple(shape), dtype=dtype)
        self.mask = np.zeros(shape, dtype=bool)
        self.method = method
        self.flat_tol = float(flat_tol)
        self.check_every = int(check_every)
        self.resting = True
        # While Q_A (the last quantity) equals P bit for bit in every cell, it is copied
        # instead of diffused: 1/5 less for a colour field. Every operation here does the same
        # to both (the same operations on the same numbers) except a deposit, which checks the
        # cells it wrote (see deposit_many).
        self.opaque = True
        self.substeps = 0  # diffusion substeps done (work counter)
        # Bumped by every method here that changes ``u`` or the mask, so that a reader (the
        # model's summary and images) can reuse what it computed from an unchanged field; a
        # write to ``u`` from outside these methods must bump it too.
        self.version = 0
        self.ticks_diffused = 0  # ticks on which diffusion ran
        self._since_check = 0
        self._since_shrink = 0
        self.quiet_box = bool(quiet_box)
        self.books = bool(books)
        self._set_mask_state(self.mask)
        self._live: tuple[int, int, int, int] | None = (0, 0, 0, 0)  # rows r0:r1, cols c0:c1 that may differ; None: any
        self._probe = (0, 0)  # the last deposit's cell (row, column)
        # What the stored numbers lack of each quantity put in minus taken out (Q,), float64:
        # the round-off of the stored dtype, carried to the next deposit instead of piling up.
        self._unstored = np.zeros(len(self.u))

    # -- state --------------------------------------------------------------------------
    @property
    def solutes(self) -> int:
        """S, the solutes carried before the colour."""
        return len(self.u) - 1 - COLOUR

    def fill(self, mask: np.ndarray, weight: float, colour) -> None:
        """Set the mask and a uniform state: P = weight / active cells, carried quantities
        P * ``colour`` (S + 4,): solutes then RGBA (see the module docstring).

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
        # Each cell rounds the same share the same way: owe the share's round-off times cells.
        self._unstored = (values - values.astype(self.u.dtype)) * cells
        self.opaque = self._alpha_is_weight(np.s_[...])
        self.resting = True
        self.version += 1
        self._live = (0, 0, 0, 0)  # uniform: no cell differs

    def totals(self) -> tuple[float, np.ndarray]:
        """(total weight, total pigment (4,)), summed in float64."""
        sums = self.amounts()
        return float(sums[0]), sums[-COLOUR:]

    def amounts(self) -> np.ndarray:
        """Totals of every quantity (Q,) (P, the solutes, then the pigment), float64.

        Over the active cells' bounding box only: every other cell holds zero, and the
        float32 to float64 sum (published every tick) costs by the cell.
        """
        box = self.u[(slice(None), slice(None)) + self._diffuser.crop]
        if not self.opaque:
            return box.sum(axis=(1, 2, 3), dtype=np.float64)
        # Q_A is P bit for bit, so its sum is P's (the same numbers in the same order).
        sums = box[:-1].sum(axis=(1, 2, 3), dtype=np.float64)
        return np.append(sums, sums[0])

    def booked(self) -> np.ndarray:
        """What came in minus what left, of every quantity (Q,), float64: :meth:`amounts` and
        the round-off the stored numbers owe (with ``books``, see :meth:`_store`)."""
        return self.amounts() + self._unstored

    def average(self) -> np.ndarray:
        """Average colour (4,) = total Q / total P; zeros for an empty field."""
        weight, pigment = self.totals()
        return pigment / weight if weight > 0 else np.zeros(4)

    def rgba(self, layer: int = 0) -> np.ndarray:
        """Colour C = Q / P of one layer, shape (ny, nx, 4), float32, clipped to [0, 1].

        Inactive cells are 0; active cells with no weight show the average colour.
        """
        p = self.u[0, layer]
        live = self.mask & (p > 0)
        # A DCS buffer (every cell active and wet) divides everywhere: a divide with where=
        # costs half as much again, and the zeros it would leave are not needed.
        everywhere = bool(live.all())
        out = (np.empty if everywhere else np.zeros)(p.shape + (4,), dtype=np.float32)
        # Divided straight into the (ny, nx, 4) output (a view of it as (4, ny, nx)): no
        # float64 temporaries, no transposed copy. The average (a sum over the whole
        # field) only when some active cell is dry.
        np.divide(self.u[-COLOUR:, layer], p, out=out.transpose(2, 0, 1), where=True if everywhere else live)
        np.clip(out, 0.0, 1.0, out=out)
        if not everywhere:
            dry = self.mask & ~live
            if dry.any():
                out[dry] = np.clip(self.average(), 0.0, 1.0)
        return out

    def carried(self, layer: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(wet cells (ny, nx) bool, what a unit of each carries (wet, Q - 1) float32, the
        field's own precision): Q / P of one layer's active cells with weight, solutes first
        (see the module docstring)."""
        wet = self.mask & (self.u[0, layer] > 0)
        return wet, (self.u[1:, layer][:, wet] / self.u[0, layer][wet]).T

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
        flat = self.u.reshape(len(self.u), self.u.shape[1], -1)
        if old.any():
            join = mask & ~old
            if join.any():
                self._share(flat, old, join)
            leave = old & ~mask
            if leave.any():
                self._merge(flat, mask, leave)
        self._set_mask_state(mask)
        self.version += 1
        self._live = None
        return True

    def nearest_active(self, cell) -> tuple[int, int]:
        """The active cell nearest to ``cell`` = (row, column); ``cell`` itself if active."""
        rows, cols = self.nearest_active_cells(np.asarray([cell]))
        return int(rows[0]), int(cols[0])

    def nearest_active_cells(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`nearest_active` of many cells (n, 2) at once: (rows (n,), columns (n,)).

        Cells are clipped to the grid first; a grid with no active cell returns them so.
        """
        ny, nx = self.mask.shape
        # np.minimum/np.maximum rather than np.clip: a few inflows a tick, and np.clip's
        # Python wrapper costs more than the work
        rows = np.minimum(np.maximum(cells[:, 0].astype(int), 0), ny - 1)
        cols = np.minimum(np.maximum(cells[:, 1].astype(int), 0), nx - 1)
        off = ~self.mask[rows, cols]
        if off.any() and self._active.size:
            d2 = ((self._active[None] - np.column_stack([rows[off], cols[off]])[:, None]) ** 2).sum(axis=2)
            rows[off], cols[off] = self._active[np.argmin(d2, axis=1)].T
        return rows, cols

    # -- exchange -----------------------------------------------------------------------
    def deposit(self, cell, weight: float, colour, layer: int = 0) -> None:
        """Add ``weight`` carrying ``colour`` (S + 4,) at the active cell nearest to ``cell``.

        P += weight and every carried quantity += weight * colour in that cell of ``layer``. A grid with no
        active cell activates ``cell`` first.
        """
        self.deposit_many(
            np.asarray([cell]), np.asarray([weight], dtype=np.float64), np.asarray([colour], dtype=np.float64), layer
        )

    def deposit_many(self, cells: np.ndarray, weights: np.ndarray, colours: np.ndarray, layer: int = 0) -> None:
        """:meth:`deposit` of n inflows at once (a tick's): cells (n, 2), weights (n,),
        colours (n, S + 4).

        The inflows of a cell are summed in float64 and stored with one rounding (a stream
        lands thousands of drops a second in the same few cells), and what that rounding
        kept back is carried to the next deposit (:meth:`_store`): P stays the sum of what
        came in, without drift, however long a run.
        """
        keep = weights > 0
        if not keep.all():
            cells, weights, colours = cells[keep], weights[keep], colours[keep]
        if not len(weights):
            return
        if not self.mask.any():
            single = np.zeros_like(self.mask)
            single[self.nearest_active(cells[0])] = True
            self.set_mask(single)
        rows, cols = self.nearest_active_cells(cells)
        self._disturb(rows, cols)
        self._probe = (int(rows[-1]), int(cols[-1]))  # a cell that differs, for _surely_mixing
        values = np.concatenate([weights[None], weights * colours.T])  # (Q, n)
        if self.books:
            self._store(layer, rows, cols, values)
        else:  # one np.add.at (it sums repeated cells), each inflow rounded as it comes
            # numpy's stubs take integer indices only, not this index tuple
            np.add.at(self.u[:, layer], (slice(None), rows, cols), values)  # type: ignore[arg-type]
        # Opaque is a property of the stored numbers, not of the colours that came in: an A a
        # rounding below 1 (the model takes the liquid node's 1 - 3e-16 as 1, ALPHA_ROUNDING)
        # mostly rounds to the same float32 Q_A as P, but not at a tie. Checking the cells
        # written keeps "Q_A = P bit for bit" true, so the copy in step() stays exact.
        self.opaque = self.opaque and self._alpha_is_weight((layer, rows, cols))
        self._wake()

    def remove(self, weight: float, near=None, report: bool = True) -> tuple[float, np.ndarray] | None:
        """Take out ``weight`` of P with what it carries; return (weight, carried (S + 4,)) taken.

        With ``near`` = None every cell gives the same fraction (the liquid leaves at the
        average colour and no cell's colour changes). With ``near`` = (row, column) whole
        columns are taken in order of distance from it, the last one in part, so the
        liquid leaves at the local colour. Asking for more than the field holds empties it.
        ``report`` = False returns None and spares the sums after the removal and the
        carrying of their round-off (a DCS buffer's: what a container gives is what its
        surface gave). Emptying takes the round-off owed to the field too (see _store).
        """
        sums = self.amounts()
        total = float(sums[0])
        if weight <= 0:
            return 0.0, np.zeros(len(self.u) - 1)
        if total <= 0:  # nothing stored: what was owed was the round-off of what left
            self._unstored = np.zeros(len(self.u))
            return 0.0, np.zeros(len(self.u) - 1)
        if weight >= total:
            self.u[...] = 0
            self._live = (0, 0, 0, 0)
            self.resting = self.opaque = True  # zeros: nothing to diffuse, Q_A = P
            # All of it, with the round-off owed to it (never below zero: that is round-off too).
            taken = np.maximum(sums + self._unstored, 0.0)
            self._unstored = np.zeros(len(self.u))
        elif near is None:
            # Subtract the fraction rather than scale by (1 - f): in float32 the rounding of
            # 1 - f is a fixed relative error of the removed amount, the same every time.
            self.u -= self.u * np.float64(weight / total)
            taken = sums * (weight / total)  # exactly: at the average
            if report:
                self._owe(sums - self.amounts(), taken)
        else:
            taken, lost = self._remove_near(weight, near)
            if report:
                self._owe(lost, taken)
            self._wake()
        self.version += 1
        if not report:
            return None
        return float(taken[0]), taken[1:]

    def _owe(self, lost: np.ndarray, taken: np.ndarray) -> None:
        """A removal took ``taken`` (Q,) from the books and the stored numbers lost ``lost`` (Q,)
        (float64 sums): the difference, their round-off, is owed to them (see _store)."""
        self._unstored = self._unstored + lost - taken

    # -- diffusion ----------------------------------------------------------------------
    def step(self, dprime: float, method: str | None = None) -> int:
        """Diffuse one tick of D' unless at rest; return the substeps done."""
        if self.resting or dprime == 0:
            return 0
        u = self.u[:-1] if self.opaque else self.u
        method = method or self.method
        region = self._ftcs_box(dprime, method)
        if region is None:
            n = self._diffuser.step(u, dprime, method)
            self._live = None
        else:
            n = self._diffuser.step_box(u, dprime, region)
        if method == "seed_side":
            u *= self.mask  # the literal stencil also writes into inactive cells
        if self.opaque:  # where P may have changed: the quiet box, else the active cells' box
            box = (slice(None),) + (self._diffuser.crop if region is None else region)
            self.u[-1][box] = self.u[0][box]
        self.substeps += n
        self.ticks_diffused += 1
        self.version += 1
        self._since_check += 1
        if self._since_check >= self.check_every:
            self._since_check = 0
            self.resting = self.is_flat()
        # Its own count: inflow every tick wakes the field and puts the rest check off.
        self._since_shrink += 1
        if self._since_shrink >= self.check_every and self.quiet_box and self._diffuser.full:
            self._since_shrink = 0
            self._live = self._loud_box()  # shrunk to what differs now
        return n

    def touch(self) -> None:
        """Call after writing :attr:`u` from outside this class: forgets what is known about
        it (the quiet box of :meth:`step`, the ``version`` readers compare)."""
        self.version += 1
        self._live = None
        self._wake()

    def is_flat(self) -> bool:
        """Whether every cell's colour is within ``flat_tol`` of its region's average.

        Checked one channel at a time on the active cells' bounding box, so that a field
        still mixing (the usual case) is found out after one channel; in the stored dtype,
        whose rounding (~1e-7 of P) is far below ``flat_tol``. A field still mixing is
        usually found out by a few cells first (:meth:`_surely_mixing`).
        """
        return not self._surely_mixing() and self._flat_everywhere()

    def _flat_everywhere(self) -> bool:
        """:meth:`is_flat` by the pass over every cell."""
        crop = (slice(None),) + self._diffuser.crop
        labels = self._labels[crop[1:]].ravel()
        count = int(self._labels.max()) + 1
        u = self.u[(slice(None),) + crop]  # (Q, L, by, bx)
        region_p = np.bincount(labels, u[0].sum(axis=0, dtype=np.float64).ravel(), count)
        region_p[region_p <= 0] = np.inf  # empty region: colour 0
        limit = self.flat_tol * u[0]
        for q in u[1:-1] if self.opaque else u[1:]:  # opaque: Q_A is P
            region_q = np.bincount(labels, q.sum(axis=0, dtype=np.float64).ravel(), count)
            colour = (region_q / region_p)[labels].reshape(u.shape[2:]).astype(u.dtype)
            if not np.all(np.abs(q - colour * u[0]) <= limit):
                return False
        return True

    # -- internals ----------------------------------------------------------------------
    def _surely_mixing(self) -> bool:
        """Whether two of a few sample cells of one region (the last deposit's, the first
        and the last active cell; front and back layer) differ in some colour channel by
        more than 2 ``flat_tol``: then one of them is more than ``flat_tol`` from the
        region's average, whatever it is, and the field is not flat. ~20 us against a pass
        over the field (0.4 ms for the tank's DCS buffer) for a field still mixing.

        The margin of 1e-5 (colour units) covers the rounding of :meth:`_flat_everywhere`'s
        float32 test, so this never says "mixing" where that would say "flat".
        """
        if not len(self._active):
            return False
        cells = np.array([self._probe, self._active[0], self._active[-1]])
        rows, cols = cells.T
        labels = self._labels[rows, cols]
        same = labels == labels[0]
        rows, cols = rows[same], cols[same]
        layers = np.array([[0], [self.u.shape[1] - 1]])
        p = self.u[0][layers, rows, cols].astype(np.float64)  # (2, s)
        q = self.u[1:][:, layers, rows, cols]  # (S + 4, 2, s)
        wet = p > 0
        if np.count_nonzero(wet) < 2:
            return False
        colour = q[:, wet] / p[wet]  # (S + 4, w)
        return bool(np.max(colour.max(axis=1) - colour.min(axis=1)) > 2 * self.flat_tol + 1e-5)

    def _alpha_is_weight(self, where) -> bool:
        """Whether Q_A equals P bit for bit in the cells ``where`` (an index of u[0])."""
        return bool(np.array_equal(self.u[-1][where], self.u[0][where]))

    def __getstate__(self) -> dict:
        """For a snapshot: what the mask gives (its active cells and regions, its diffuser),
        the nearest cells' order and an opaque field's Q_A are made again on reading, not
        stored (the diffuser's masks are views, which pickle copies in band)."""
        derived = ("_active", "_labels", "_near_order", "_diffuser")
        state = {k: v for k, v in self.__dict__.items() if k not in derived} | {"_near_key": None}
        if self.opaque:  # Q_A is P bit for bit: a fifth of the bytes, made again on reading
            state["u"] = self.u[:-1]
        return state

    def __setstate__(self, state: dict) -> None:
        if state["opaque"]:
            state["u"] = np.concatenate([state["u"], state["u"][:1]])
        self.__dict__.update(state)
        self._active = np.argwhere(self.mask)
        self._labels = ndimage.label(self.mask)[0]
        self._diffuser = Diffuser(self.mask, len(self.u), self.u.shape[1], self.u.dtype)

    def _set_mask_state(self, mask: np.ndarray) -> None:
        self.mask = mask.copy()
        self._active = np.argwhere(mask)
        self._near_key: tuple[float, ...] | None = None  # the order of _nearest_columns is the old mask's
        self._labels = ndimage.label(mask)[0]
        self._diffuser = Diffuser(mask, len(self.u), self.u.shape[1], self.u.dtype)

    def _ftcs_box(self, dprime: float, method: str) -> tuple[slice, slice] | None:
        """Rows and columns FTCS must cover this tick, or None for the whole step.

        Every cell outside ``_live`` holds the same value per quantity in every layer, so
        its fluxes are exactly 0 and it stays so; each substep can change only cells one
        step further out. So ``n`` substeps on ``_live`` grown by ``n``, with no flux at
        that box's edges (every flux there is 0 anyway), do exactly what the whole grid
        would. Worth it only below about 85% of the grid: the box is copied in and out.
        """
        if self._live is None or not self.quiet_box or not self._diffuser.full:
            return None
        if method == "auto":
            method = choose_method(dprime, self._diffuser.rectangular)
        if method != "ftcs":
            return None
        n = substeps_for(dprime)
        ny, nx = self.mask.shape
        r0, r1, c0, c1 = self._live
        if r0 >= r1:  # nothing differs: nothing moves
            return slice(0, 0), slice(0, 0)
        r0, r1, c0, c1 = max(r0 - n, 0), min(r1 + n, ny), max(c0 - n, 0), min(c1 + n, nx)
        self._live = (r0, r1, c0, c1)
        if (r1 - r0) * (c1 - c0) > 0.85 * ny * nx:
            return slice(None), slice(None)
        return slice(r0, r1), slice(c0, c1)

    def _disturb(self, rows: np.ndarray, cols: np.ndarray) -> None:
        """Cells (rows[k], cols[k]) were written: grow the quiet box's complement to hold them."""
        if self._live is None or not len(rows):
            return
        r0, r1, c0, c1 = self._live
        lo_r, hi_r, lo_c, hi_c = int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1
        if r0 < r1:
            lo_r, hi_r, lo_c, hi_c = min(lo_r, r0), max(hi_r, r1), min(lo_c, c0), max(hi_c, c1)
        self._live = (lo_r, hi_r, lo_c, hi_c)

    def _loud_box(self) -> tuple[int, int, int, int]:
        """The bounding box of the cells that differ, in any quantity or layer, from the last
        cell's layer 0 (outside it every cell holds those values): ~ a tenth of a substep."""
        loud = (self.u != self.u[:, :1, -1:, -1:]).any(axis=(0, 1))  # (ny, nx)
        rows, cols = np.flatnonzero(loud.any(axis=1)), np.flatnonzero(loud.any(axis=0))
        if not rows.size:
            return (0, 0, 0, 0)
        return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1

    def _wake(self) -> None:
        self.resting = False
        self._since_check = 0
        self.version += 1

    def _share(self, flat: np.ndarray, old: np.ndarray, join: np.ndarray) -> None:
        receivers, donors = to_nearest(join, old)
        shares = np.bincount(donors, minlength=old.size) + 1
        flat[:, :, receivers] = flat[:, :, donors] / shares[donors]
        unique = np.unique(donors)
        flat[:, :, unique] /= shares[unique]

    def _merge(self, flat: np.ndarray, mask: np.ndarray, leave: np.ndarray) -> None:
        sources, targets = to_nearest(leave, mask)
        moved = flat[:, :, sources].copy()
        flat[:, :, sources] = 0
        np.add.at(flat, (slice(None), slice(None), targets), moved)  # type: ignore[arg-type]  # numpy stubs: ints only

    def _store(self, layer: int, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> None:
        """Add ``values`` (Q, n) to the cells (``rows``, ``cols``) (n,) of ``layer``, summed per
        cell in float64 and rounded once, with the round-off owed by earlier operations.

        In float32 a cell of a few thousand holds its P to about 2e-4: adding the same drop to
        it again and again rounds the same way, and the error grew with every drop. What the
        stored numbers lack of what came in (``_unstored``, (Q,) float64) goes into the first
        cell, but for a quantity it would make negative there (it waits). Few numpy calls, and
        none of its Python-level ones (np.unique): a tick's deposit runs with cold caches,
        where each costs several microseconds; a tick's inflows land in a few cells.
        """
        plane = self.u[:, layer]  # (Q, ny, nx), a view
        nx = plane.shape[2]
        flat = (rows * nx + cols).tolist()
        index = dict.fromkeys(flat)  # the cells, once each
        if len(index) == 1:
            cells: tuple = (slice(None), int(rows[0]), slice(int(cols[0]), int(cols[0]) + 1))  # (Q, 1) view
            sums = values.sum(axis=1, keepdims=True)
        else:
            for i, cell in enumerate(index):
                index[cell] = i
            sums = np.zeros((len(self.u), len(index)))
            # numpy's stubs take integer indices only, not this index tuple
            np.add.at(sums, (slice(None), [index[cell] for cell in flat]), values)  # type: ignore[arg-type]
            cells = (slice(None),) + np.divmod(list(index), nx)
        wanted = plane[cells] + sums  # (Q, k) float64
        owed = np.where(wanted[:, 0] + self._unstored >= 0, self._unstored, 0.0)
        wanted[:, 0] += owed
        plane[cells] = wanted
        # what this rounding kept back, and what is still owed
        self._unstored = self._unstored - owed + (wanted - plane[cells]).sum(axis=1)

    def _remove_near(self, weight: float, near) -> tuple[np.ndarray, np.ndarray]:
        """Take ``weight`` of P (and the matching Q) from whole columns (all layers of a cell)
        in order of distance from ``near`` = (row, column), the last one in part. Returns what
        was taken, exactly (Q,), and what the stored numbers lost (Q,), both float64 sums over
        the cells touched."""
        cells, columns = self._nearest_columns(weight, near)  # (m, 2), (m,)
        cumulative = np.cumsum(columns)
        k = int(np.searchsorted(cumulative, weight))  # columns cells[:k] go whole
        whole = self.u[:, :, cells[:k, 0], cells[:k, 1]]
        taken = whole.sum(axis=(1, 2), dtype=np.float64)
        lost = taken.copy()
        self.u[:, :, cells[:k, 0], cells[:k, 1]] = 0
        touched = cells[: k + 1]  # the last one in part
        self._disturb(touched[:, 0], touched[:, 1])
        if k < len(cells):
            j, i = cells[k]
            left = weight - (cumulative[k - 1] if k else 0.0)
            before = self.u[:, :, j, i].astype(np.float64)  # (Q, layers)
            self.u[:, :, j, i] -= self.u[:, :, j, i] * np.float64(left / columns[k])
            taken += before.sum(axis=1) * (left / columns[k])
            lost += (before - self.u[:, :, j, i]).sum(axis=1)
        return taken, lost

    def _nearest_columns(self, weight: float, near) -> tuple[np.ndarray, np.ndarray]:
        """The active cells nearest to ``near`` (m, 2), in order of distance (ties in cell
        order), and their columns' P summed over the layers in float64 (m,), far enough that
        these hold ``weight`` (all active cells if they do not).

        An outflow takes a few columns of thousands, every tick while a cup pours: the order
        is kept while ``near`` and the mask stay, and the columns are summed a chunk at a time.
        A prefix of a cumulative sum is the cumulative sum of that prefix, so what is taken
        is what the sum over every column would give, bit for bit.
        """
        key = tuple(float(x) for x in near)
        if self._near_key != key:
            d2 = ((self._active - np.asarray(key)) ** 2).sum(axis=1)
            self._near_order = self._active[np.argsort(d2, kind="stable")]
            self._near_key = key
        order = self._near_order
        size = 64
        while True:
            cells = order[:size]
            columns = self.u[0][:, cells[:, 0], cells[:, 1]].sum(axis=0, dtype=np.float64)
            if size >= len(order) or np.cumsum(columns)[-1] >= weight:
                return cells, columns
            size *= 8


def to_nearest(cells: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the `cells` (bool, any shape) and of the cell of `mask` (the same
    shape) nearest to each."""
    nearest = ndimage.distance_transform_edt(~mask, return_distances=False, return_indices=True)
    where = np.nonzero(cells)
    return np.ravel_multi_index(where, mask.shape), np.ravel_multi_index(tuple(a[where] for a in nearest), mask.shape)
