"""Chemistry on the colour grids: what each cell holds, its pH and its colour (DESIGN 9.2).

The colour fields carry a scene's species as solutes (``nodes/colour/field.py``): a cell of
weight P holds X_s = P c_s / c_ref,s of species s, c in mol/m^3 and c_ref,s the largest
concentration of s in the scene's solutions (so that X / P is of order 1, as a colour is, and
the fields' float32 holds it to ~1e-7 of that). A cell's "carried" vector per unit weight is
(X / P, then the painted RGBA); from it:

- the pH, by the speciation of c = (X / P) c_ref (ideal solutions);
- the colour: the light through ``path_cm`` of the cell's liquid (Beer–Lambert, CIE 1931,
  D65), times the painted colour. The rule for a painted colour in a solution: it is a filter
  of that colour, as a dye whose transmittance is the colour would be. A solution's own liquid
  is painted white, so a solution alone shows its chemistry's colour, and a painted liquid in
  no solution shows its paint; both mixed in one cell show the product.

Under a key (one image of one field) a cell is solved again, and its light computed again,
only once what it holds has moved far enough from what it was solved at: its pH by more
than ``ph_resolve`` to first order (the root's response dx/dc, kept from its solve, times the
move), or any solute by more than ``resolve`` (in units of c_ref; this bounds the indicators'
own share of the colour and the first-order step). A diffusing front away from
the equivalence point moves a cell's pH far slower than its solutes, so most cells keep their
answer through most ticks, and a field at rest costs nothing. A cell solved again starts
Newton from its pH to first order (its last root plus the response times the move, at most
``PREDICT`` away). What a key keeps is float32, as the fields hold what they carry; the pH is
solved in float64.

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .optics import Optics
from .speciation import Speciation
from .species import table

LITRES_PER_M3 = 1000.0
WHITE = (1.0, 1.0, 1.0, 1.0)  # the painted colour of a solution's own liquid
TOL = 1e-3  # pH units: the Newton tolerance per cell (1e-2 costs as much, for 18 times the colour error: bench chem)
PH_RESOLVE = 3e-3  # a cell is solved again once its pH moved this much to first order (bench chem)
RESOLVE = 1e-2  # ... or a solute moved this much (c_ref units; bench chem)
PREDICT = 1.0  # pH units: the longest first-order step taken as Newton's start


def molarities(scene) -> tuple[list[str], dict[str, np.ndarray]]:
    """The species keys of a scene's solutions (sorted) and each solution's concentrations
    (S,) mol/m^3 by name ("" is water: zeros)."""
    solutions = {s.name: dict(s.species) for s in scene.solutions}
    keys = sorted({k for s in solutions.values() for k in s})
    molar = {name: np.array([given.get(k, 0.0) for k in keys]) * LITRES_PER_M3 for name, given in solutions.items()}
    return keys, molar | {"": np.zeros(len(keys))}


class CellChemistry:
    """Per-cell pH and colour of a scene with solutions (see the module docstring)."""

    def __init__(self, scene, tol: float = TOL, resolve: float = RESOLVE, ph_resolve: float = PH_RESOLVE) -> None:
        self.keys, self.molar = molarities(scene)
        species = [table().species[k] for k in self.keys]
        self.speciation = Speciation(species, scene.chemistry.temperature_c)
        # the light depends only on the species with a coloured form: their forms alone
        self._coloured = np.array([i for i, s in enumerate(species) if s.coloured], dtype=int)
        coloured = [species[i] for i in self._coloured]
        self._coloured_forms = Speciation(coloured, scene.chemistry.temperature_c)
        self.optics = Optics(coloured, scene.chemistry.path_cm)
        stacked = np.array(list(self.molar.values()))  # (solutions + 1, S)
        self.scale = np.where(stacked.max(axis=0) > 0, stacked.max(axis=0), 1.0)  # c_ref (S,) mol/m^3
        self.tol, self.resolve, self.ph_resolve = float(tol), float(resolve), float(ph_resolve)
        self.rows_solved = 0  # cells solved so far (all keys): what the chemistry has cost
        self._last: dict = {}  # key -> _Solved

    @property
    def solutes(self) -> int:
        """S, the species carried."""
        return len(self.keys)

    def carried(self, molar: np.ndarray, painted) -> np.ndarray:
        """The carried vector (S + 4,) of liquid of ``molar`` (S,) mol/m^3 painted ``painted`` (4,)."""
        return np.concatenate([np.asarray(molar, dtype=np.float64) / self.scale, np.asarray(painted, dtype=np.float64)])

    def molar_of(self, carried: np.ndarray) -> np.ndarray:
        """Concentrations (..., S) mol/m^3 of carried vectors (..., S + 4)."""
        return np.asarray(carried)[..., : self.solutes] * self.scale

    def colours(self, carried: np.ndarray, key=None, wet=None) -> tuple[np.ndarray, np.ndarray]:
        """(RGBA (cells, 4) in [0, 1], pH (cells,)) of cells of ``carried`` (cells, S + 4).

        With a ``key``, only the cells that moved since the last call with it are solved (see
        the module docstring); ``wet`` (a grid's bool mask, ``cells`` of it True) places the
        cells in their grid, so that a cell keeps its answer as others dry or wet, else they
        are matched by their order."""
        return self.colours_of([(carried, key, wet)])[0]

    def colours_of(self, grids: list[tuple]) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`colours` of several grids, ``(carried, key, wet)`` each, at once: the cells
        that moved in any of them are solved together, as numpy's cost is mostly per call."""
        held = []
        for carried, key, wet in grids:
            by_channel = np.asarray(carried, dtype=np.float32).T  # (S + 4, cells), as the fields hold it
            last = self._held(key, wet, by_channel.shape[1])
            held.append((by_channel, last, *self._moved(last, by_channel[: self.solutes])))
            if key is not None:
                self._last[key] = last
        self._solve([(last, by_channel[: self.solutes], rows, guess) for by_channel, last, rows, guess in held])
        out = []
        for by_channel, last, *_ in held:
            rgba = np.empty_like(by_channel[self.solutes :])
            np.multiply(by_channel[self.solutes : -1], last.rgb, out=rgba[:3])
            rgba[3] = by_channel[-1]
            out.append((np.clip(rgba, 0.0, 1.0, out=rgba).T, -last.x))
        return out

    def _held(self, key, wet: np.ndarray | None, cells: int) -> _Solved:
        """What ``key``'s ``cells`` were last solved at, placed as ``wet`` places them now."""
        last = self._last.get(key) if key is not None else None
        if last is not None and wet is not None and last.wet is not None and last.wet.shape == wet.shape:
            return last if np.array_equal(last.wet, wet) else last.moved_to(wet)
        if last is not None and len(last.x) == cells and wet is None:
            return last
        return _Solved.fresh(self.solutes, cells, wet)

    def _moved(self, last: _Solved, solutes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cells of ``last`` whose ``solutes`` (S, cells) per weight moved too far from what
        they were solved at (never solved: NaN, moved), and where their log10 [H+] is to first
        order (Newton's start: within ``PREDICT`` of the last root)."""
        move = solutes - last.solutes
        drift = np.einsum("sc,sc->c", move, last.response)  # NaN: never solved
        near = (np.abs(drift) <= self.ph_resolve) & (np.abs(move, out=move).max(axis=0) <= self.resolve)
        rows = np.flatnonzero(~near)
        step = np.clip(drift[rows], -PREDICT, PREDICT)
        return rows, last.x[rows] + np.where(np.isnan(step), 0.0, step)

    def _solve(self, moved: list[tuple[_Solved, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """Solve again, in one pass, the cells ``rows`` of each ``last`` at ``solutes`` (S, cells),
        Newton from ``guess`` (rows,)."""
        moved = [m for m in moved if len(m[2])]
        if not moved:
            return
        now = np.concatenate([solutes.take(rows, axis=1) for _, solutes, rows, _ in moved], axis=1)  # (S, m)
        guess = np.concatenate([guess for *_, guess in moved])
        totals = now.T * (self.scale / LITRES_PER_M3)  # mol/L
        x = self.speciation.solve(totals, guess, tol=self.tol)
        rgb = self.optics.rgb(self._coloured_forms.forms(totals[:, self._coloured], x)).T
        # dx / d(mol/L) at the roots found, in one pass after Newton's: the tail of a solve is
        # many passes of a few cells, each pass paying numpy's cost per call
        response = (self.speciation.response(totals, x) * (self.scale / LITRES_PER_M3)).T
        start = 0
        for last, _, rows, _ in moved:
            part = slice(start, start + len(rows))
            last.x[rows] = x[part]
            for kept, found in ((last.rgb, rgb), (last.response, response), (last.solutes, now)):
                for row, values in zip(kept, found[:, part], strict=True):  # a row at a time: 3x numpy's 2-D put
                    row[rows] = values
            start = part.stop
        self.rows_solved += start


@dataclass
class _Solved:
    """What a key's cells were last solved at and gave, one column per cell."""

    wet: np.ndarray | None  # the grid's mask placing the cells (None: matched by order)
    solutes: np.ndarray  # (S, cells) float32 per weight, as solved (NaN: never)
    response: np.ndarray  # (S, cells) float32 dx / d(solute per weight) there
    x: np.ndarray  # (cells,) float64 log10 [H+]
    rgb: np.ndarray  # (3, cells) float32 the light through them, linear sRGB

    @classmethod
    def fresh(cls, solutes: int, cells: int, wet: np.ndarray | None) -> _Solved:
        """Cells never solved."""
        nan = np.full((solutes, cells), np.nan, dtype=np.float32)
        light = np.ones((3, cells), dtype=np.float32)
        return cls(None if wet is None else wet.copy(), nan, np.zeros_like(nan), np.full(cells, -7.0), light)

    def moved_to(self, wet: np.ndarray) -> _Solved:
        """The same cells placed by a new mask ``wet``: those wet before keep their answer, the
        others take a never-solved cell's (one column appended, so that each array is one take)."""
        assert self.wet is not None
        place = np.full(wet.size, len(self.x))
        place[self.wet.ravel()] = np.arange(len(self.x))
        source = place[wet.ravel()]
        blank = _Solved.fresh(len(self.solutes), 1, None)
        pairs = zip(self._arrays(), blank._arrays(), strict=True)
        return _Solved(wet.copy(), *(np.concatenate([old, new], axis=-1).take(source, axis=-1) for old, new in pairs))

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return self.solutes, self.response, self.x, self.rgb
