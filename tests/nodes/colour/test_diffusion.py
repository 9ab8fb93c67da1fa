"""Diffusion steppers: conservation, positivity, accuracy against the exact reference."""

import numpy as np
import pytest

from liquidlab.nodes.colour.diffusion import Diffuser, choose_method, seed_side_step, substeps_for
from liquidlab.nodes.colour.reference import exact

TICKS_PER_SECOND = 120


def disk_mask(n=26, radius=11.5):
    yy, xx = np.mgrid[0:n, 0:n]
    return (xx - (n - 1) / 2) ** 2 + (yy - (n - 1) / 2) ** 2 <= radius**2


def rect_mask(ny=20, nx=24):
    return np.ones((ny, nx), dtype=bool)


def sharp_field(mask, layers=3, fields=1):
    """Values in [0, 1] with sharp edges: a block and a one-cell drop on the top layer."""
    u = np.zeros((fields, layers) + mask.shape)
    cy, cx = np.argwhere(mask).mean(axis=0).astype(int)
    u[:, 0, cy - 3 : cy + 2, cx - 5 : cx] = 1.0
    u[:, 0, cy + 3, cx + 4] = 1.0
    u[:, 1:, cy - 1 : cy + 1, :] = 0.6
    return u * mask


DPRIMES = [0.0, 0.01, 0.1, 1 / 6, 0.17, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0]


@pytest.mark.parametrize("domain", ["disk", "rect"])
def test_default_is_within_one_8bit_level_of_the_exact_solution_after_one_second(domain):
    mask = disk_mask() if domain == "disk" else rect_mask()
    u0 = sharp_field(mask)
    worst = 0.0
    for dprime in DPRIMES:
        d = Diffuser(mask, 1, 3, np.float64)
        u = u0.copy()
        for _ in range(TICKS_PER_SECOND):
            d.step(u, dprime)
        worst = max(worst, np.abs(u - exact(u0, mask, TICKS_PER_SECOND * dprime)).max())
    assert worst <= 1 / 255


@pytest.mark.parametrize(
    "method,domain", [("ftcs", "disk"), ("lod", "disk"), ("ftcs", "rect"), ("lod", "rect"), ("dct", "rect")]
)
def test_every_gamut_safe_method_meets_the_accuracy_target_at_small_and_large_dprime(method, domain):
    mask = disk_mask() if domain == "disk" else rect_mask()
    u0 = sharp_field(mask)
    for dprime in (0.1, 1.0, 10.0):
        d = Diffuser(mask, 1, 3, np.float64)
        u = u0.copy()
        for _ in range(TICKS_PER_SECOND):
            d.step(u, dprime, method)
        assert np.abs(u - exact(u0, mask, TICKS_PER_SECOND * dprime)).max() <= 1 / 255, dprime


def test_dct_step_is_exact_to_round_off_on_a_rectangle_inside_a_larger_grid():
    mask = np.zeros((14, 17), dtype=bool)
    mask[2:11, 3:15] = True  # fills its bounding box: the DCT applies to the block
    u0 = np.random.default_rng(3).random((5, 3) + mask.shape) * mask
    d = Diffuser(mask, 5, 3, np.float64)
    assert d.rectangular
    u = u0.copy()
    d.step(u, 2.5, "dct")
    assert np.abs(u - exact(u0, mask, 2.5)).max() < 1e-12
    assert not u[:, :, ~mask].any()


@pytest.mark.parametrize("method,domain", [("ftcs", "disk"), ("lod", "disk"), ("dct", "rect"), ("seed", "disk")])
def test_totals_are_conserved_in_float64(method, domain):
    mask = disk_mask() if domain == "disk" else rect_mask()
    u = np.random.default_rng(1).random((5, 3) + mask.shape) * mask
    before = u.sum(axis=(1, 2, 3))
    d = Diffuser(mask, 5, 3, np.float64)
    for _ in range(50):
        d.step(u, 0.15 if method == "seed" else 3.0, method)
    assert np.allclose(u.sum(axis=(1, 2, 3)), before, rtol=1e-12, atol=0)
    assert not u[:, :, ~mask].any()  # nothing leaks into inactive cells


def test_float32_ftcs_conserves_to_1e6_over_1e4_substeps():
    # A liquid-like field: a uniform weight with dye blobs (white noise in every cell is
    # not what a colour grid holds, and drifts several times more).
    mask = disk_mask()
    u = (3.0 * mask + 2.0 * sharp_field(mask, fields=5)).astype(np.float32)
    before = u.sum(axis=(1, 2, 3), dtype=np.float64)
    d = Diffuser(mask, 5, 3, np.float32)
    for _ in range(1000):
        d.step(u, 10 * 1 / 6, "ftcs")  # 10 substeps a tick
    drift = np.abs(u.sum(axis=(1, 2, 3), dtype=np.float64) / before - 1).max()
    assert drift <= 1e-6


@pytest.mark.parametrize("dprime", [0.17, 0.5, 1.0, 10.0])
@pytest.mark.parametrize("domain", ["disk", "rect"])
def test_maximum_principle_for_a_one_cell_drop(dprime, domain):
    mask = disk_mask() if domain == "disk" else rect_mask()
    u = np.where(mask, 0.2, 0.0)[None, None].repeat(3, axis=1)
    j, i = np.argwhere(mask)[len(np.argwhere(mask)) // 3]
    u[0, 0, j, i] = 1.0
    d = Diffuser(mask, 1, 3, np.float64)
    for _ in range(30):
        lo, hi = u[:, :, mask].min(), u[:, :, mask].max()
        d.step(u, dprime)
        assert u[:, :, mask].min() >= lo - 1e-12
        assert u[:, :, mask].max() <= hi + 1e-12


@pytest.mark.parametrize("method,domain", [("ftcs", "disk"), ("lod", "disk"), ("ftcs", "rect"), ("dct", "rect")])
def test_float32_colours_stay_in_the_input_range_next_to_a_much_heavier_cell(method, domain):
    """F7: a colour Q/P leaves [min, max] of the inputs by at most 1e-6 in float32, even in
    cells holding 1/5000 of the peak weight (the float32 DCT was 1e-5 out here)."""
    mask = disk_mask() if domain == "disk" else rect_mask()
    j, i = np.argwhere(mask)[len(np.argwhere(mask)) // 3]
    p = np.where(mask, 1e-2, 0.0)[None].repeat(3, axis=0)
    p[0, j, i] = 50.0
    c = np.full((4,) + p.shape, 0.75)
    c[:, 0, j, i] = 0.25  # the heavy cell has the least colour
    u = np.concatenate([p[None], c * p[None]]).astype(np.float32)
    d = Diffuser(mask, 5, 3, np.float32)
    for _ in range(5):
        d.step(u, 1.0, method)
        colour = u[1:, :, mask].astype(np.float64) / u[0][:, mask]
        assert 0.25 - 1e-6 <= colour.min() and colour.max() <= 0.75 + 1e-6


def test_seed_one_step_scheme_blows_up_at_dprime_1_and_the_default_does_not():
    mask = disk_mask()
    drop = np.zeros((1, 3) + mask.shape)
    drop[0, 0, 13, 13] = 1.0
    seed, default = drop.copy(), drop.copy()
    d = Diffuser(mask, 1, 3, np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(60):
            d.step(seed, 1.0, "seed")
            d.step(default, 1.0)
    assert not np.abs(seed).max() < 1e6  # huge, inf or nan
    assert 0.0 <= default.min() and default.max() <= 1.0


def test_seed_side_stencil_is_not_conservative():
    u = np.ones((1, 3, 10, 10))
    seed_side_step(u, 0.1)
    assert abs(u.sum() - 300.0) > 1.0


def test_lines_split_at_mask_edges_so_separate_regions_never_exchange():
    mask = np.zeros((8, 12), dtype=bool)
    mask[1:7, 1:5] = True
    mask[1:7, 6:11] = True  # a one-cell gap between the two regions
    u = np.zeros((1, 2) + mask.shape)
    u[0, :, 1:7, 1:5] = 1.0
    for method in ("ftcs", "lod"):
        v = u.copy()
        d = Diffuser(mask, 1, 2, np.float64)
        for _ in range(20):
            d.step(v, 4.0, method)
        assert np.abs(v[..., 6:11]).max() == 0.0, method
        assert np.isclose(v.sum(), u.sum(), rtol=1e-13)


def test_substeps_keep_each_step_at_or_below_one_sixth():
    assert [substeps_for(x) for x in (0.0, 0.1, 1 / 6, 0.17, 1.0, 10.0)] == [0, 1, 1, 2, 6, 60]


def test_default_uses_ftcs_for_small_dprime_and_an_unconditional_method_for_large():
    assert choose_method(0.09, rectangular=False) == "ftcs"
    assert choose_method(0.09, rectangular=True) == "ftcs"
    assert choose_method(10.0, rectangular=False) == "lod"
    assert choose_method(10.0, rectangular=True) == "dct"


def test_bad_arguments_are_rejected_with_the_reason():
    d = Diffuser(disk_mask(), 1, 3)
    u = np.zeros((1, 3, 26, 26), np.float32)
    with pytest.raises(ValueError, match="D'"):
        d.step(u, -1.0)
    with pytest.raises(ValueError, match="unknown method"):
        d.step(u, 0.1, "crank")
    with pytest.raises(ValueError, match="rectangular"):
        d.step(u, 0.1, "dct")
