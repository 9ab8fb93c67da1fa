"""The moving-cup tick's shortcuts against the unoptimised computation or an oracle:
opacity judged by the stored numbers and an inflow alpha a rounding below 1 taken as 1,
removal near a point from a cached order and a prefix of the columns, the quick "still
mixing" test before the rest check, FTCS a few quantities at a time, the sums of an opaque
field, a DCS buffer's removal without its report, and the image of a wet grid."""

import numpy as np
import pytest

from liquidlab.nodes.colour import diffusion
from liquidlab.nodes.colour.diffusion import Diffuser
from liquidlab.nodes.colour.field import ColourField
from liquidlab.nodes.colour.model import ColourModel

from .events import as_event
from .test_model import place, small_scene

RED = np.array([0.9, 0.1, 0.1, 1.0])
# A mix of opaque colours made elsewhere, by volume: A = 1 - 3e-16, as the liquid node's
# ``cap.volume @ cap.colour / total`` gives it (a dot product against a pairwise sum).
ROUNDED = np.array([0.76, 0.78, 0.92, 0.9999999999999997])


def disk(n=40, radius=17.0):
    yy, xx = np.mgrid[0:n, 0:n]
    c = (n - 1) / 2
    return (xx - c) ** 2 + (yy - c) ** 2 <= radius**2


def field(mask, dtype=np.float32, colour=(0.3, 0.5, 0.9, 1.0), **options):
    f = ColourField(mask.shape, 3, dtype=dtype, **options)
    f.fill(mask, 5000.0, colour)
    return f


# -- opacity ------------------------------------------------------------------------------
def test_opacity_follows_the_stored_numbers_and_the_shortcut_is_exact():
    """A deposit keeps a field opaque exactly while Q_A is still P bit for bit (A = 1 - 3e-16
    usually rounds away in float32, but not at a rounding tie); the shortcut (Q_A copied from
    P) against the same field diffusing all five quantities."""
    quick, full = field(disk()), field(disk())
    rng = np.random.default_rng(1)
    kept = 0
    for _ in range(60):
        cells, weights = rng.integers(8, 32, size=(4, 2)), rng.uniform(0.5, 3.0, 4)
        for f in (quick, full):
            f.deposit_many(cells, weights, np.tile(ROUNDED, (4, 1)))
        assert quick.opaque == np.array_equal(quick.u[4], quick.u[0])
        kept += quick.opaque
        full.opaque = False  # the unoptimised computation
        for f in (quick, full):
            f.step(0.3)
        assert np.array_equal(quick.u, full.u)  # bit for bit, Q_A included
    assert kept >= 1


def test_a_translucent_colour_or_a_float64_rounding_makes_a_field_translucent():
    translucent = field(disk())
    translucent.deposit((20, 20), 5.0, [0.2, 0.3, 0.4, 0.5])
    assert not translucent.opaque
    wide = field(disk(), dtype=np.float64)  # in float64, w (1 - 3e-16) is not w
    wide.deposit((20, 20), 3.0, ROUNDED)
    assert not np.array_equal(wide.u[4], wide.u[0]) and not wide.opaque
    assert not field(disk(), colour=ROUNDED, dtype=np.float64).opaque


def run_inflows(alpha: float, dtype=np.float32) -> ColourModel:
    model = ColourModel(small_scene(), dtype=dtype)
    model.set_view([0.05, 0.4, -0.6])
    place(model)
    for k in range(30):
        model.inflow(
            *as_event(
                dict(
                    container="tank",
                    position=[0.02 * np.cos(k), 0.04, 0.02 * np.sin(k)],
                    volume=1e-6 * (1 + k % 3),
                    colour=[*ROUNDED[:3], alpha],
                    source="pour",
                )
            )
        )
        model.step(1 / 120)
    return model


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_an_inflow_alpha_a_rounding_below_one_is_opaque(dtype):
    """The liquid node's mix of opaque colours keeps the surface and the DCS buffer opaque,
    exactly as the same inflows with A = 1 do (ties and float64 included)."""
    rounded, exact = run_inflows(ROUNDED[3], dtype), run_inflows(1.0, dtype)
    for name in ("tank", "cup"):
        for key, f in rounded.fields(name).items():
            assert f.opaque and np.array_equal(f.u[4], f.u[0])
            assert np.array_equal(f.u, exact.fields(name)[key].u)


def test_a_translucent_inflow_alpha_stays_translucent():
    model = run_inflows(0.999)
    for f in model.fields("tank").values():
        assert not f.opaque and not np.array_equal(f.u[4], f.u[0])


# -- removal near a point -----------------------------------------------------------------
def remove_near_reference(f: ColourField, weight: float, near) -> None:
    """The unoptimised removal: every column summed and sorted, each time."""
    active = f._active
    columns = f.u[0].sum(axis=0, dtype=np.float64)[tuple(active.T)]
    d2 = ((active - np.asarray(near, dtype=np.float64)) ** 2).sum(axis=1)
    order = np.argsort(d2, kind="stable")
    cumulative = np.cumsum(columns[order])
    k = int(np.searchsorted(cumulative, weight))
    whole = active[order[:k]]
    f.u[:, :, whole[:, 0], whole[:, 1]] = 0
    if k < order.size:
        j, i = active[order[k]]
        left = weight - (cumulative[k - 1] if k else 0.0)
        f.u[:, :, j, i] -= f.u[:, :, j, i] * np.float64(left / columns[order[k]])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_removal_near_a_point_matches_the_full_sort_bit_for_bit(dtype):
    mask = disk()
    quick, slow = field(mask, dtype), field(mask, dtype)
    rng = np.random.default_rng(4)
    per_cell = 5000.0 / mask.sum()
    near = (20, 20)
    for tick in range(80):
        if tick % 5 == 0:
            near = tuple(int(x) for x in rng.integers(0, 40, size=2))  # some outside the disk
        if tick == 40:  # a new mask: the cached order is dropped
            for f in (quick, slow):
                f.set_mask(disk(radius=14.0))
        cells = rng.integers(5, 35, size=(3, 2))
        for f in (quick, slow):
            f.deposit_many(cells, np.full(3, 2.0), np.tile(RED, (3, 1)))
            f.step(0.2)
        # a part of one column, a few, and more than the first chunk of 64 columns
        weight = per_cell * float(rng.choice([0.4, 7.5, 150.0]))
        quick.remove(weight, near=near, report=tick % 2 == 0)  # the cells alike either way
        remove_near_reference(slow, weight, near)
        slow.version += 1
        slow._unstored = quick._unstored.copy()  # the round-off owed: not what is compared here
        assert np.array_equal(quick.u, slow.u)


def test_removal_of_more_than_all_columns_hold_takes_them_all():
    f = field(disk())
    f.remove(1e9, near=(3, 3))
    assert not f.u.any()


def test_a_dcs_buffer_removal_without_report_changes_the_field_alike():
    a, b = field(np.ones((30, 40), bool)), field(np.ones((30, 40), bool))
    for f in (a, b):
        f.deposit((0, 5), 40.0, RED)
        f.step(0.093)
    assert a.remove(12.0, near=(0, 7), report=False) is None
    assert b.remove(12.0, near=(0, 7)) is not None
    assert np.array_equal(a.u, b.u) and a.version == b.version


# -- rest check ---------------------------------------------------------------------------
def test_the_quick_mixing_test_never_contradicts_the_full_rest_check():
    rng = np.random.default_rng(9)
    said_mixing = 0
    for trial in range(300):
        mask = disk() if trial % 2 else np.ones((24, 30), bool)
        f = field(mask, flat_tol=1e-4)
        cells = np.argwhere(mask)[rng.integers(0, mask.sum(), size=2)]
        # colours from visibly mixed down to just inside and just outside the tolerance
        spread = float(rng.choice([1e-1, 3e-4, 2.2e-4, 2e-4, 1.5e-4, 5e-5]))
        colour = np.clip(np.array([0.3, 0.5, 0.9, 1.0]) + spread * rng.normal(size=4), 0, 1)
        colour[3] = 1.0
        f.deposit_many(cells, np.array([30.0, 1e-3]), np.array([colour, colour]))
        for _ in range(int(rng.integers(0, 30))):
            f.step(0.3)
        if f._surely_mixing():
            said_mixing += 1
            assert not f._flat_everywhere()
        assert f.is_flat() == f._flat_everywhere()
    assert said_mixing > 10


def test_colours_within_twice_the_tolerance_are_not_called_mixing():
    """Two halves 0.9 flat_tol either side of the average: flat, though the sample cells
    (first and last active, the last deposit) differ by 1.8 flat_tol."""
    f = field(np.ones((20, 30), bool), flat_tol=1e-4)
    base = np.array([0.3, 0.5, 0.9, 1.0])
    for half, sign in ((slice(0, 15), 1.0), (slice(15, 30), -1.0)):
        colour = base + sign * np.array([0.9e-4, 0.9e-4, 0.9e-4, 0.0])
        f.u[1:, :, :, half] = f.u[0][None, :, :, half] * colour[:, None, None, None]
    f.touch()
    f._probe = (0, 0)
    assert f._flat_everywhere() and not f._surely_mixing() and f.is_flat()


def test_a_fresh_deposit_is_found_mixing_by_the_quick_test():
    f = field(np.ones((30, 40), bool))
    f.deposit((0, 12), 30.0, RED)
    f.step(0.093)
    assert f._surely_mixing() and not f.is_flat()


# -- FTCS ---------------------------------------------------------------------------------
def cases():
    rng = np.random.default_rng(2)
    yield np.ones((60, 90), bool), (slice(None), slice(None)), rng
    yield np.ones((60, 90), bool), (slice(0, 37), slice(10, 80)), rng
    yield disk(70, 30.0), None, rng


@pytest.mark.parametrize("dprime", [0.093, 0.5])
def test_ftcs_a_few_quantities_at_a_time_is_bit_for_bit_all_at_once(monkeypatch, dprime):
    for mask, box, rng in cases():
        u0 = (rng.random((4, 3) + mask.shape) * mask).astype(np.float32)
        results = []
        for group in (diffusion.FTCS_GROUP_CELLS, 10**9):  # grouped, then all at once
            monkeypatch.setattr(diffusion, "FTCS_GROUP_CELLS", group)
            d, u = Diffuser(mask, 5, 3, np.float32), u0.copy()
            for _ in range(5):
                d.step(u, dprime) if box is None else d.step_box(u, dprime, box)
            results.append(u)
        assert np.array_equal(*results)


def explicit_euler_float64(u: np.ndarray, r: float) -> np.ndarray:
    """An independent oracle: one explicit step of the no-flux Laplacian on a full
    (F, L, ny, nx) grid, from edge-padded copies (a ghost cell equal to its neighbour
    carries no flux), in float64."""
    v = np.pad(u.astype(np.float64), ((0, 0), (1, 1), (1, 1), (1, 1)), mode="edge")
    c = v[:, 1:-1, 1:-1, 1:-1]
    lap = (
        v[:, :-2, 1:-1, 1:-1]
        + v[:, 2:, 1:-1, 1:-1]
        + v[:, 1:-1, :-2, 1:-1]
        + v[:, 1:-1, 2:, 1:-1]
        + v[:, 1:-1, 1:-1, :-2]
        + v[:, 1:-1, 1:-1, 2:]
        - 6 * c
    )
    return c + r * lap


def test_ftcs_on_a_full_grid_matches_a_float64_oracle_and_conserves():
    rng = np.random.default_rng(6)
    u = (rng.random((4, 3, 30, 44)) + 0.5).astype(np.float32)
    u[:, 0, :3, 10:20] += 4.0  # a sharp deposit at the top
    want = u.astype(np.float64)
    before = u.sum(axis=(1, 2, 3), dtype=np.float64)
    d = Diffuser(np.ones((30, 44), bool), 5, 3, np.float32)
    for _ in range(100):
        d.step(u, 0.15)
        want = explicit_euler_float64(want, 0.15)
    assert np.abs(u - want).max() <= 2e-6 * np.abs(want).max()
    assert np.allclose(u.sum(axis=(1, 2, 3), dtype=np.float64), before, rtol=1e-7, atol=0)


# -- sums and images ----------------------------------------------------------------------
def test_the_sums_of_an_opaque_field_are_the_five_sums():
    f = field(disk())
    f.deposit((12, 20), 50.0, RED)
    for _ in range(10):
        f.step(0.3)
    assert f.opaque
    weight, pigment = f.totals()
    box = f.u[(slice(None), slice(None)) + f._diffuser.crop]
    sums = box.sum(axis=(1, 2, 3), dtype=np.float64)
    assert weight == sums[0] and np.array_equal(pigment, sums[1:])


@pytest.mark.parametrize("mask", [np.ones((30, 50), bool), disk()])
def test_the_image_of_a_wet_grid_is_the_masked_division(mask):
    f = field(mask)
    f.deposit((3, 4), 50.0, RED)
    f.step(0.3)
    want = np.zeros(mask.shape + (4,), np.float32)
    p = f.u[0, 0]
    live = mask & (p > 0)
    np.divide(f.u[1:, 0], p, out=want.transpose(2, 0, 1), where=live)
    np.clip(want, 0, 1, out=want)
    assert np.array_equal(f.rgba(0), want)
