"""Surface grid geometry: placement, the polygon mask with holes, re-masking on update."""

import numpy as np
import pytest
from matplotlib.path import Path

from liquidlab.nodes.colour.surface import SurfaceGrid, inside_polygon


def regular_polygon(k, radius, centre=(0.0, 0.0), y=0.1, phase=0.0):
    a = phase + 2 * np.pi * np.arange(k) / k
    return np.stack([centre[0] + radius * np.cos(a), np.full(k, y), centre[1] + radius * np.sin(a)], 1)


def test_inside_polygon_matches_matplotlib_on_a_concave_polygon():
    poly = np.array([[0.0, 0.0], [1.0, 0.1], [0.4, 0.45], [1.0, 0.9], [0.1, 1.0], [0.2, 0.5]])
    xs = np.linspace(-0.05, 1.05, 61)
    zs = np.linspace(-0.05, 1.05, 57)
    ours = inside_polygon(xs, zs, poly)
    gx, gz = np.meshgrid(xs, zs)
    oracle = Path(poly).contains_points(np.stack([gx.ravel(), gz.ravel()], 1)).reshape(ours.shape)
    assert np.array_equal(ours, oracle)
    assert np.array_equal(inside_polygon(xs, zs, poly[::-1]), ours)  # either orientation


def test_grid_is_2r_across_centred_under_c_in_the_ripple_convention():
    g = SurfaceGrid(radius=0.12, spacing=0.003, layers=3)
    assert g.n == 80
    g.place(np.array([0.5, 0.3, -0.2]), 0.25)
    assert np.allclose(g.origin, [0.5 - 0.12, 0.25, -0.2 - 0.12])
    # C is on the corner between the four middle cells; a point just +x, +z of it is in (40, 40).
    assert g.cell_of([0.5 + 1e-4, 0.25, -0.2 + 1e-4]) == (40, 40)
    assert g.cell_of([0.5 + 0.004, 0.0, -0.2 - 0.0001]) == (39, 41)
    assert g.cell_of([9.0, 0.0, -9.0]) == (0, 79)  # clipped


def test_mask_is_the_section_minus_the_holes():
    g = SurfaceGrid(radius=0.05, spacing=0.002, layers=2)
    g.place(np.zeros(3), 0.1)
    section = regular_polygon(16, 0.045)
    hole = regular_polygon(8, 0.012, centre=(0.02, 0.0))
    mask = g.mask_for(section, [hole])
    centres = g.origin[0] + g.spacing * (np.arange(g.n) + 0.5)
    x, z = np.meshgrid(centres, centres)
    points = np.stack([x.ravel(), z.ravel()], 1)
    expected = Path(section[:, [0, 2]]).contains_points(points) & ~Path(hole[:, [0, 2]]).contains_points(points)
    assert np.array_equal(mask.ravel(), expected)


def test_a_sliver_section_still_gets_one_cell_and_an_empty_one_none():
    g = SurfaceGrid(radius=0.05, spacing=0.01, layers=1)
    g.place(np.zeros(3), 0.0)
    sliver = np.array([[0.001, 0, 0.001], [0.002, 0, 0.001], [0.0015, 0, 0.0018]])
    mask = g.mask_for(sliver)
    assert mask.sum() == 1 and mask[g.cell_of(sliver.mean(axis=0))]
    assert g.mask_for(np.zeros((0, 3))) is None


def test_update_remasks_only_when_the_horizontal_geometry_changes_and_conserves():
    g = SurfaceGrid(radius=0.05, spacing=0.0025, layers=3, dtype=np.float64)
    centre = np.array([0.0, 0.05, 0.0])
    section = regular_polygon(12, 0.04, y=0.05)
    g.place(centre, 0.05)
    g.field.fill(g.mask_for(section), 500.0, [0.2, 0.4, 0.6, 1.0])
    assert not g.update(section, 0.05, centre)
    assert not g.update(section + [0, 0.01, 0], 0.06, centre)  # only the level rose
    assert g.origin[1] == 0.06
    tilted = regular_polygon(12, 0.04, centre=(0.01, 0.0), y=0.06) * [1.0, 1.0, 0.7]
    assert g.update(tilted, 0.06, centre, holes=[regular_polygon(6, 0.01, y=0.06)])
    assert g.field.totals()[0] == pytest.approx(500.0, rel=1e-14)
