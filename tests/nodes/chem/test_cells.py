"""CellChemistry: each cell's pH against an independent solve of its charge balance, only the
cells that moved solved again, and the rule for a painted colour in a solution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from liquidlab.nodes.chem.cells import WHITE, CellChemistry
from liquidlab.nodes.world.scene import load_scene

TITRATION = Path(__file__).resolve().parents[3] / "launch" / "scenes" / "titration.toml"
KW, KA_BTB = 10**-13.995, 10**-7.10  # CRC 25 °C; bromothymol blue's HIn- / In2-


def btb_ph(hcl: float, naoh: float, btb: float) -> float:
    """pH of HCl, NaOH and bromothymol blue (mol/L; the indicator added as its monoanion):
    h + Na = Kw / h + Cl + BTB (1 + Ka / (Ka + h)), solved by brentq."""

    def balance(ph: float) -> float:
        h = 10.0**-ph
        return h + naoh - KW / h - hcl - btb * (1 + KA_BTB / (KA_BTB + h))

    return brentq(balance, -1.0, 15.0, xtol=1e-13)


@pytest.fixture(scope="module")
def scene():
    return load_scene(TITRATION)


def front(chem: CellChemistry, cells: int, seed: int = 0) -> np.ndarray:
    """Carried vectors (cells, S + 4) from the scene's acid to a fifth of it replaced by base,
    painted white."""
    share = np.linspace(0.0, 0.2, cells)[:, None]
    molar = (1 - share) * chem.molar["acid"] + share * chem.molar["base"]
    return np.array([chem.carried(m, WHITE) for m in molar])


def test_every_cell_has_the_ph_of_its_own_charge_balance(scene):
    chem = CellChemistry(scene, tol=1e-10)
    carried = front(chem, 60)
    _, ph = chem.colours(carried)
    molar = chem.molar_of(carried.astype(np.float32)) / 1000.0  # mol/L, as the chemistry takes it
    expected = [btb_ph(*m[[chem.keys.index(k) for k in ("HCl", "NaOH", "BTB")]]) for m in molar]
    assert ph == pytest.approx(expected, abs=1e-8)
    assert ph.min() < 3 and ph.max() > 12  # through the equivalence point


def test_only_the_cells_whose_ph_or_solutes_moved_beyond_resolve_are_solved_again(scene):
    chem = CellChemistry(scene, tol=1e-10, resolve=1e-5, ph_resolve=1e-3)
    carried = front(chem, 200)
    first_rgba, first_ph = chem.colours(carried, key="tank")
    assert chem.rows_solved == 200
    chem.colours(carried.copy(), key="tank")
    assert chem.rows_solved == 200, "nothing changed: nothing is solved"
    naoh, hcl = chem.keys.index("NaOH"), chem.keys.index("HCl")
    acid, steep = int(np.argmin(first_ph)), int(np.argmin(np.abs(first_ph - 7.0)))
    moved = carried.copy()
    moved[[3, 150], naoh] += 1e-3  # beyond resolve
    moved[acid, hcl] += 1e-6  # below resolve, and pH ~ -log10(acid): moves ~1e-7
    moved[steep, naoh] += 1e-6  # below resolve, but at the equivalence point pH moves far more
    rgba, ph = chem.colours(moved, key="tank")
    assert chem.rows_solved == 203
    fresh_rgba, fresh_ph = CellChemistry(scene, tol=1e-10).colours(moved)
    assert ph[[3, 150, steep]] == pytest.approx(fresh_ph[[3, 150, steep]], abs=1e-3)
    assert abs(fresh_ph[steep] - first_ph[steep]) > 1e-3, "the steep cell's pH did move"
    assert ph[acid] == first_ph[acid] and np.array_equal(rgba[acid], first_rgba[acid])
    assert abs(fresh_ph[acid] - ph[acid]) < 1e-6, "and the acid cell kept a pH still right"
    assert ph == pytest.approx(fresh_ph, abs=1e-3) and rgba == pytest.approx(fresh_rgba, abs=1e-3)


def test_a_cell_solved_again_starts_newton_from_its_ph_to_first_order(scene):
    """Its last root plus the response times the move: a small move past ``ph_resolve`` at
    the equivalence point is solved in one Newton pass (from the last root itself, Newton's
    first step there exceeds tol)."""
    chem = CellChemistry(scene, tol=1e-3, resolve=1.0, ph_resolve=1e-3)
    carried = front(chem, 400)
    _, ph = chem.colours(carried, key="tank")
    cell = int(np.argmin(np.abs(ph - 7.0)))  # buffered by the indicator alone: steep
    moved = carried.copy()
    moved[cell, chem.keys.index("NaOH")] += 1e-5
    passes = []
    terms = chem.speciation._terms
    chem.speciation._terms = lambda *a: passes.append(len(a[0])) or terms(*a)  # type: ignore[method-assign]
    _, moved_ph = chem.colours(moved, key="tank")
    exact = CellChemistry(scene, tol=1e-12).colours(moved)[1][cell]
    assert abs(moved_ph[cell] - ph[cell]) > 10 * chem.tol, "the move is past ph_resolve and past tol"
    assert passes == [1, 1], "one cell: one Newton pass, then its response at the root"
    assert moved_ph[cell] == pytest.approx(exact, abs=1e-6)


def test_a_different_count_of_cells_is_solved_anew_and_keys_are_apart(scene):
    chem = CellChemistry(scene)
    carried = front(chem, 50)
    chem.colours(carried, key="tank")
    chem.colours(carried[:40], key="tank")
    chem.colours(carried, key="cup")
    assert chem.rows_solved == 140


def test_a_painted_colour_in_a_solution_filters_its_chemistry_colour(scene):
    chem = CellChemistry(scene)
    acid = chem.molar["acid"]
    red = np.array([0.9, 0.2, 0.1, 1.0])
    cells = np.array([chem.carried(acid, WHITE), chem.carried(chem.molar[""], red), chem.carried(acid, red)])
    rgba, ph = chem.colours(cells)
    yellow = rgba[0]
    assert yellow[0] > yellow[2] + 0.2 and yellow[1] > yellow[2] + 0.2, "bromothymol blue in acid is yellow"
    assert rgba[1] == pytest.approx(red), "water with paint shows the paint"
    assert rgba[2] == pytest.approx(np.append(yellow[:3] * red[:3], 1.0)), "both: the product"
    assert ph[1] == pytest.approx(7.0, abs=0.01)


def test_on_a_grid_a_cell_keeps_its_answer_as_others_wet_and_dry(scene):
    chem = CellChemistry(scene)
    carried = front(chem, 30)
    wet = np.zeros((6, 6), dtype=bool)
    wet.flat[:30] = True
    _, ph = chem.colours(carried, key="cup", wet=wet)
    grown = wet.copy()
    grown.flat[30] = True
    _, grown_ph = chem.colours(np.vstack([carried, carried[-1:]]), key="cup", wet=grown)
    assert chem.rows_solved == 31 and np.array_equal(grown_ph[:30], ph)
    shrunk = grown.copy()
    shrunk.flat[0] = False
    chem.colours(np.vstack([carried[1:], carried[-1:]]), key="cup", wet=shrunk)
    assert chem.rows_solved == 31


def test_grids_solved_together_give_each_its_own_answer_in_one_pass(scene):
    together, alone = CellChemistry(scene, tol=1e-10), CellChemistry(scene, tol=1e-10)
    tank, cup = front(together, 40), front(together, 25)[::-1]
    passes = []
    solve = together.speciation.solve
    together.speciation.solve = lambda *a, **k: passes.append(len(a[0])) or solve(*a, **k)  # type: ignore[method-assign]
    both = together.colours_of([(tank, "tank", None), (cup, "cup", None)])
    assert passes == [65], "one Newton over both grids' cells"
    for (rgba, ph), (carried, key) in zip(both, ((tank, "tank"), (cup, "cup"))):
        own_rgba, own_ph = alone.colours(carried, key=key)
        np.testing.assert_allclose(ph, own_ph, atol=1e-9)
        np.testing.assert_allclose(rgba, own_rgba, atol=1e-9)
    moved = cup.copy()
    moved[3, together.keys.index("NaOH")] += 1e-3
    together.colours_of([(tank, "tank", None), (moved, "cup", None)])
    assert passes == [65, 1], "then only the cell that moved, whichever grid holds it"
