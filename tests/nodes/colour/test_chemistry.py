"""The titration on the colour grids (DESIGN 9.2): acid with bromothymol blue, base poured in at
one point. Before, yellow everywhere; during, blue where the base landed and yellow far from
it, the pH rising across the front between (a strong acid and base: the green of pH 7, tested
in ``tests/nodes/chem/test_optics.py``, is only its few cells); mixed, the pH of all that was
added. Every cell's pH is checked against an independent solve of its own charge balance, and
the grid's moles against what went in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from liquidlab.messages import InflowEvent
from liquidlab.nodes.chem.cells import CellChemistry
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.world.scene import load_scene

from ..chem.test_cells import btb_ph
from .test_model import body_faces, ring

TITRATION = Path(__file__).resolve().parents[3] / "launch" / "scenes" / "titration.toml"
LEVEL = 0.004 + 5e-3 / (2 * math.sqrt(2) * 0.12**2)  # 5 L in the octagonal tank
CENTRE = np.array([0.0, 0.1, 0.0])
LANDING, FAR = np.array([0.07, LEVEL, 0.0]), np.array([-0.07, LEVEL, 0.0])
POURED_M3 = 4e-4  # 400 mL of 0.1 M NaOH onto 5 L of 6 mM HCl: past the equivalence point


def placed(chem: CellChemistry | None = None) -> ColourModel:
    model = ColourModel(load_scene(TITRATION))
    if chem is not None:
        model.chem = chem
    model.update_container("tank", ring(8, 0.12, y=LEVEL), LEVEL, CENTRE, math.hypot(0.12, 0.1))
    return model


def pour(model: ColourModel) -> None:
    event = InflowEvent(container="tank", position=LANDING, volume=POURED_M3, colour=[1.0, 1, 1, 1], origin="tap")
    assert model.chem is not None
    model.inflow(event, solutes=model.chem.molar["base"])


def pixel(model: ColourModel, point) -> tuple[np.ndarray, float]:
    """(RGBA, pH) of the published surface image's cell under ``point``."""
    image = model.surface("tank")
    ph = model.ph("tank")
    assert image is not None and ph is not None
    col, row = (int((point[k] - image.origin[k]) // image.spacing) for k in (0, 2))
    return image.rgba[row, col], float(ph[row, col])


def cell_ph_against_oracle(model: ColourModel) -> float:
    """The largest |pH - oracle| over the tank's wet cells."""
    assert model.chem is not None
    wet, carried = model.fields("tank")["surface"].carried(0)
    molar = model.chem.molar_of(carried) / 1000.0
    order = [model.chem.keys.index(k) for k in ("HCl", "NaOH", "BTB")]
    expected = np.array([btb_ph(*m[order]) for m in molar])
    return float(np.abs(model.ph("tank")[wet] - expected).max())


def is_yellow(rgba) -> bool:
    return rgba[0] > rgba[2] + 0.2 and rgba[1] > rgba[2] + 0.2


def is_blue(rgba) -> bool:
    return rgba[2] > rgba[0] + 0.2


def test_before_the_pour_the_acid_is_yellow_everywhere_at_its_ph():
    model = placed()
    image, ph = model.surface("tank"), model.ph("tank")
    wet = image.mask
    assert ph[wet] == pytest.approx(
        btb_ph(0.006, 0.0, 4e-5), abs=1e-4
    )  # Newton to 1e-2 pH: its last step lands far below
    assert all(is_yellow(c) for c in image.rgba[wet][::97])
    assert np.ptp(image.rgba[wet], axis=0).max() < 1e-6


@pytest.mark.parametrize("exact", [True, False], ids=["exact", "default"])
def test_while_it_spreads_blue_where_the_base_landed_yellow_far_away(exact):
    scene = load_scene(TITRATION)
    model = placed(CellChemistry(scene, tol=1e-10, resolve=0.0) if exact else None)
    model.surface("tank")  # solved once before the pour, as the running node does
    pour(model)
    for _ in range(120):
        model.step(1 / 120)
        model.surface("tank")
    (near, near_ph), (far, far_ph) = pixel(model, LANDING), pixel(model, FAR)
    assert near_ph > 7.6 and is_blue(near)
    assert far_ph < 6.0 and is_yellow(far)
    image, ph = model.surface("tank"), model.ph("tank")
    row = int((LANDING[2] - image.origin[2]) // image.spacing)
    line = ph[row][image.mask[row]]  # from far (-x) to past the landing point
    rising = line[: int((LANDING[0] - image.origin[0]) // image.spacing) - int(image.mask[row].argmax())]
    assert np.all(np.diff(rising) > -1e-6) and rising[-1] - rising[0] > 5, "a front from the acid up to the base"
    assert cell_ph_against_oracle(model) < (1e-6 if exact else 0.02)


def test_once_mixed_the_ph_is_that_of_all_added_and_no_mole_is_lost():
    model = placed()
    pour(model)
    for _ in range(40):
        model.step(30.0)  # minutes of diffusion: D' in the hundreds, the scheme stable
    volume_l = 5.0 + POURED_M3 * 1e3
    uniform = btb_ph(0.006 * 5.0 / volume_l, 0.1 * POURED_M3 * 1e3 / volume_l, 4e-5)
    image, ph = model.surface("tank"), model.ph("tank")
    assert ph[image.mask] == pytest.approx(uniform, abs=0.02)
    assert all(is_blue(c) for c in image.rgba[image.mask][::97])
    field = model.fields("tank")["surface"]
    moles = model.chem.molar_of(field.amounts()[1:]) / model.per_m3  # mol per species
    keys = model.chem.keys
    expected = {"HCl": 0.006 * 5.0, "NaOH": 0.1 * POURED_M3 * 1e3, "BTB": 4e-5 * volume_l}
    assert moles == pytest.approx([expected[k] for k in keys], rel=1e-5)


def test_a_ticks_images_and_ph_are_solved_in_one_pass():
    model = placed()
    model.set_view(np.array([0.0, 0.2, 1.0]))  # a viewer and faces: the tank gets its DCS buffer
    model.set_side_faces("tank", *body_faces(ring(8, 0.12, y=LEVEL), 0.004))
    assert model.chem is not None
    passes = []
    solve = model.chem.speciation.solve
    model.chem.speciation.solve = lambda *a, **k: passes.append(len(a[0])) or solve(*a, **k)  # type: ignore[method-assign]
    assert model.surface("tank") is not None and model.side("tank") is not None  # both asked for once
    pour(model)
    model.step(1 / 120)
    passes.clear()
    model.surface("tank")
    assert len(passes) == 1, "the surface and the DCS buffer that changed, together"
    model.side("tank"), model.ph("tank"), model.ph_range("tank")
    assert len(passes) == 1, "then nothing more"
