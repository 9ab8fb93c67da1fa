"""Colour field bookkeeping: deposits, removal, re-masking, rest."""

import numpy as np
import pytest

from liquidlab.nodes.colour.field import ColourField

BLUE = np.array([0.1, 0.2, 0.9, 1.0])
RED = np.array([0.9, 0.1, 0.1, 1.0])


def disk(n=30, radius=12.0, cx=None, cy=None):
    cx = (n - 1) / 2 if cx is None else cx
    cy = (n - 1) / 2 if cy is None else cy
    yy, xx = np.mgrid[0:n, 0:n]
    return (xx - cx) ** 2 + (yy - cy) ** 2 <= radius**2


def filled(mask, weight=1000.0, colour=BLUE, dtype=np.float64, **options):
    f = ColourField(mask.shape, 3, dtype=dtype, **options)
    f.fill(mask, weight, colour)
    return f


def colours(f):
    """Colour Q/P of every active cell in every layer, shape (4, cells)."""
    return (f.u[1:][:, :, f.mask] / f.u[0][:, f.mask]).reshape(4, -1)


def test_fill_is_uniform_and_totals_equal_the_weight():
    f = filled(disk())
    weight, pigment = f.totals()
    assert weight == pytest.approx(1000.0, rel=1e-14)
    assert np.allclose(pigment, 1000.0 * BLUE, rtol=1e-14)
    cells = f.u[0][:, f.mask]
    assert np.allclose(cells, 1000.0 / (3 * f.mask.sum()), rtol=1e-14)
    assert not f.u[:, :, ~f.mask].any()


def test_deposit_adds_weight_and_pigment_in_the_top_layer_of_the_nearest_active_cell():
    mask = np.zeros((5, 5), dtype=bool)
    mask[1:4, 1:4] = True
    f = filled(mask, weight=9.0 * 3)
    f.deposit((0, 2), 2.0, RED)  # (0, 2) is inactive; (1, 2) is the nearest active cell
    assert f.u[0, 0, 1, 2] == pytest.approx(3.0)
    assert np.allclose(f.u[1:, 0, 1, 2], 1.0 * BLUE + 2.0 * RED)
    assert f.u[0, 1, 1, 2] == pytest.approx(1.0)  # lower layers untouched
    assert not f.resting


def test_deposit_on_an_empty_grid_activates_the_cell():
    f = ColourField((6, 6), 2, dtype=np.float64)
    f.deposit((4, 1), 5.0, RED)
    assert f.mask.sum() == 1 and f.mask[4, 1]
    assert f.totals()[0] == 5.0


def test_remove_at_the_average_keeps_every_cell_colour_and_takes_exactly_the_weight():
    f = filled(disk())
    f.deposit((15, 15), 200.0, RED)
    for _ in range(20):
        f.step(0.15)
    before_colours = colours(f)
    weight, pigment = f.totals()
    taken_w, taken_q = f.remove(300.0)
    assert taken_w == pytest.approx(300.0, rel=1e-12)
    assert np.allclose(taken_q / taken_w, pigment / weight, rtol=1e-12)
    assert f.totals()[0] == pytest.approx(weight - 300.0, rel=1e-13)
    assert np.allclose(colours(f), before_colours, rtol=1e-12)


def test_remove_near_takes_the_local_colour():
    mask = np.ones((10, 20), dtype=bool)
    f = filled(mask, weight=600.0)
    f.u[1:, :, :, :10] = f.u[0][None, :, :, :10] * RED[:, None, None, None]  # left half red
    f.touch()  # written from outside the class
    taken_w, taken_q = f.remove(25.0, near=(5, 1))  # about 8 columns' worth, all on the left
    assert taken_w == pytest.approx(25.0, rel=1e-12)
    assert np.allclose(taken_q / taken_w, RED, rtol=1e-12)
    assert f.totals()[0] == pytest.approx(575.0, rel=1e-13)


def test_remove_more_than_held_empties_the_field():
    f = filled(disk(), weight=10.0)
    taken_w, taken_q = f.remove(50.0)
    assert taken_w == pytest.approx(10.0)
    assert np.allclose(taken_q, 10.0 * BLUE)
    assert f.totals()[0] == 0.0


@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-13), (np.float32, 1e-6)])
def test_remasking_conserves_weight_and_pigment_and_mixes_only_existing_colours(dtype, tol):
    f = filled(disk(), dtype=dtype)
    f.deposit((15, 8), 300.0, RED)
    for _ in range(10):
        f.step(0.15)
    rng = np.random.default_rng(4)
    weight, pigment = f.totals()
    for _ in range(40):
        lo, hi = colours(f).min(axis=1), colours(f).max(axis=1)
        mask = disk(radius=rng.uniform(4, 14), cx=rng.uniform(10, 19), cy=rng.uniform(10, 19))
        mask &= ~disk(radius=3, cx=rng.uniform(5, 25), cy=rng.uniform(5, 25))  # a moving hole
        f.set_mask(mask)
        assert np.array_equal(f.mask, mask)
        assert not f.u[:, :, ~mask].any()
        c = colours(f)
        assert np.all(c.min(axis=1) >= lo - 1e-6) and np.all(c.max(axis=1) <= hi + 1e-6)
    w, q = f.totals()
    assert abs(w / weight - 1) <= tol
    assert np.all(np.abs(q / pigment - 1) <= tol)


def test_cells_that_join_copy_their_donor_colour():
    mask = np.zeros((4, 6), dtype=bool)
    mask[1:3, 1:3] = True
    f = filled(mask, weight=12.0)
    f.u[1:, :, 1, 1] = f.u[0, :, 1, 1] * RED[:, None]  # one red cell
    new = mask.copy()
    new[1, 0] = True  # joins next to the red cell
    f.set_mask(new)
    assert np.allclose(f.u[1:, :, 1, 0] / f.u[0, :, 1, 0], RED[:, None])
    assert f.u[0, 0, 1, 0] == pytest.approx(f.u[0, 0, 1, 1])  # an equal share


def test_an_empty_mask_is_refused_while_liquid_is_held():
    f = filled(disk())
    assert not f.set_mask(np.zeros_like(f.mask))
    assert f.mask.any() and f.totals()[0] == pytest.approx(1000.0)


def test_a_flat_field_does_no_work_until_an_inflow_and_rests_again():
    f = filled(disk(), check_every=4)
    assert sum(f.step(0.1) for _ in range(50)) == 0
    f.deposit((15, 15), 1.0, RED)
    work = [f.step(0.1) for _ in range(3000)]
    assert work[0] == 1 and sum(work) > 0
    assert work[-100:] == [0] * 100  # at rest again
    assert f.resting and f.is_flat()
    assert f.substeps == sum(work)
    expected = (1000.0 * BLUE + RED) / 1001.0
    assert np.abs(colours(f) - expected[:, None]).max() <= f.flat_tol


def test_rgba_is_the_top_layer_colour_with_inactive_cells_zero():
    f = filled(disk())
    f.deposit((15, 15), 100.0, RED)
    rgba = f.rgba()
    assert rgba.shape == (30, 30, 4) and rgba.dtype == np.float32
    expected = f.u[1:, 0, 15, 15] / f.u[0, 0, 15, 15]
    assert np.allclose(rgba[15, 15], expected, rtol=1e-6)
    assert not rgba[~f.mask].any()
    assert np.allclose(rgba[f.mask & ~(np.arange(30)[:, None] == 15)][0], BLUE, rtol=1e-6)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_rgba_shows_the_average_in_dry_active_cells_and_clips_rounding(dtype):
    f = filled(disk(), dtype=dtype)
    f.deposit((15, 15), 100.0, RED)
    f.u[:, 0, 15, 10] = 0  # an active cell with no weight
    f.u[1, 0, 14, 15] = 1.00001 * f.u[0, 0, 14, 15]  # a red a rounding above its weight
    rgba = f.rgba()
    average = f.u[1:].sum(axis=(1, 2, 3), dtype=np.float64) / f.u[0].sum(dtype=np.float64)
    assert np.allclose(rgba[15, 10], average, rtol=1e-6)
    assert rgba[14, 15, 0] == 1.0
    assert np.allclose(rgba[15, 15], f.u[1:, 0, 15, 15] / f.u[0, 0, 15, 15], rtol=1e-6)
    assert rgba.dtype == np.float32 and not rgba[~f.mask].any()


@pytest.mark.parametrize("dprime", [0.17, 0.5, 1.0, 10.0])
@pytest.mark.parametrize("grid", ["masked", "rectangle"])
def test_no_cell_leaves_the_previous_range_after_a_one_cell_drop(dprime, grid):
    mask = disk() if grid == "masked" else np.ones((24, 30), dtype=bool)
    f = filled(mask, check_every=10**9)
    f.deposit(tuple(np.argwhere(mask)[7]), 30.0, RED)  # a one-cell drop near the edge
    for _ in range(40):
        c, p = colours(f), f.u[0][:, f.mask]
        f.step(dprime)
        c_new, p_new = colours(f), f.u[0][:, f.mask]
        assert np.all(c_new >= c.min(axis=1)[:, None] - 1e-12)
        assert np.all(c_new <= c.max(axis=1)[:, None] + 1e-12)
        assert p_new.min() >= p.min() - 1e-12 and p_new.max() <= p.max() + 1e-12


def test_opaque_liquid_keeps_alpha_pigment_equal_to_weight_and_translucent_diffuses_it():
    f = filled(disk(), dtype=np.float32)
    f.deposit((15, 15), 40.0, RED)
    for _ in range(30):
        f.step(0.5)
    f.set_mask(disk(radius=10))
    f.remove(10.0, near=(15, 12))
    assert f.opaque and np.array_equal(f.u[4], f.u[0])
    f.deposit((15, 15), 40.0, [0.1, 0.9, 0.1, 0.2])  # translucent: A is a colour like any
    assert not f.opaque
    a_before = f.u[4].sum(dtype=np.float64)
    for _ in range(30):
        f.step(0.5)
    assert not np.allclose(f.u[4], f.u[0])
    assert f.u[4].sum(dtype=np.float64) == pytest.approx(a_before, rel=1e-6)
    alpha = f.u[4][:, f.mask] / f.u[0][:, f.mask]
    assert alpha.min() >= 0.2 - 1e-6 and alpha.max() <= 1.0 + 1e-6


@pytest.mark.parametrize("dprime", [0.05, 0.7, 4.0])
def test_solutes_are_carried_as_the_weight_is_conserved_positive_and_within_what_came_in(dprime):
    """DESIGN 9.2: a field with S solutes moves them with P through fills, deposits, removals
    near a point and at the average, mask changes and diffusion: each total is what came in
    less what was taken (float64 books kept by hand here), no cell goes negative, and no
    cell's X / P leaves the range of what was put in (the diffusion is positive)."""
    rng = np.random.default_rng(3)
    f = ColourField((24, 24), 3, dtype=np.float32, solutes=2)
    carried = np.array([0.8, 0.0, *BLUE])  # per unit weight: 2 solutes, then RGBA
    f.fill(disk(24, 10.0), 500.0, carried)
    books = 500.0 * np.concatenate([[1.0], carried])
    inputs = [carried]
    for tick in range(200):
        if tick % 3 == 0:
            cells = rng.integers(4, 20, size=(4, 2))
            weights = rng.uniform(0.1, 3.0, 4)
            vectors = np.column_stack([rng.uniform(0, 1, (4, 2)), np.tile(RED, (4, 1))])
            f.deposit_many(cells, weights, vectors)
            books += np.concatenate([[weights.sum()], weights @ vectors])
            inputs.extend(vectors)
        if tick % 7 == 0:
            weight, taken = f.remove(rng.uniform(1.0, 6.0), near=tuple(rng.integers(5, 19, 2)))
            books -= np.concatenate([[weight], taken])
        if tick % 50 == 25:
            f.set_mask(disk(24, 9.0 + (tick % 100) / 25, cx=11.0 + tick % 3))
        f.step(dprime)
    assert np.allclose(f.amounts(), books, rtol=2e-6, atol=1e-9)
    assert f.u.min() >= 0
    wet = f.u[0] > 1e-3 * f.u[0].max()
    ratios = f.u[1:3][:, wet] / f.u[0][wet]
    lows, highs = np.min(inputs, axis=0)[:2], np.max(inputs, axis=0)[:2]
    assert (ratios.min(axis=1) >= lows - 1e-5).all() and (ratios.max(axis=1) <= highs + 1e-5).all()
    assert f.solutes == 2 and f.totals()[1].shape == (4,)


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_a_pickled_field_steps_bit_for_bit_as_the_original_and_stores_no_diffuser(alpha):
    """The colour node's snapshot pickles its fields (DESIGN 2.4): the diffuser, made from the
    mask, is made again on reading instead of stored (its masks are views, pickled as copies),
    and so is an opaque field's Q_A (it is P bit for bit)."""
    import pickle

    f = filled(disk(100, 45.0), dtype=np.float32)
    f.deposit((50, 20), 40.0, np.append(RED[:3], alpha))
    f.step(0.8)
    assert f.opaque == (alpha == 1.0)
    buffers: list = []
    stream = pickle.dumps(f, protocol=5, buffer_callback=buffers.append)
    assert len(stream) < 0.01 * f.u.nbytes, "only the field's own arrays, out of band"
    stored = sum(b.raw().nbytes for b in buffers)
    assert (stored < 0.85 * f.u.nbytes) == f.opaque, "an opaque field's Q_A is not stored"
    copy = pickle.loads(stream, buffers=buffers)
    assert np.array_equal(copy.u, f.u) and copy.opaque == f.opaque
    for field in (f, copy):
        for _ in range(5):
            field.deposit((50, 60), 5.0, BLUE)
            field.step(0.8)
    assert np.array_equal(copy.u, f.u)
