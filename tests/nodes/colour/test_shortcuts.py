"""The colour node's shortcuts against the full computation: the quiet box of FTCS on a DCS
buffer, stacked face normals and fragments, masks from the section's bounding box, and the
summary and images reused while a field is unchanged."""

import math

import numpy as np
import pytest

from liquidlab.nodes.colour.field import ColourField
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.side import SideBuffer, face_normals, fragments, ws_axis
from liquidlab.nodes.colour.surface import SurfaceGrid, inside_polygon

from .events import as_event
from .test_model import place, small_scene

RED = np.array([0.9, 0.1, 0.1, 1.0])
GREEN = np.array([0.1, 0.8, 0.2, 0.5])


def _pair(shape=(48, 80), dtype=np.float32, colour=(0.3, 0.5, 0.9, 1.0)):
    """The same full-grid field twice: with the quiet box, and always on the whole grid."""
    fields = [ColourField(shape, 3, dtype=dtype, quiet_box=q, check_every=4) for q in (True, False)]
    for f in fields:
        f.fill(np.ones(shape, dtype=bool), 5000.0, colour)
    return fields


def _same(a: ColourField, b: ColourField) -> None:
    assert np.array_equal(a.u, b.u)  # bit for bit, not approximately


@pytest.mark.parametrize("dprime", [0.093, 0.5, 1.2])  # 1, 3 and 8 FTCS substeps
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_quiet_box_steps_bit_for_bit_as_the_whole_grid(dprime, dtype):
    quick, full = _pair(dtype=dtype)
    rng = np.random.default_rng(3)
    smaller = 0
    for tick in range(300):
        if tick % 7 == 0:  # inflow at the top row, as in a DCS buffer
            cols = rng.integers(10, 30, size=3)
            cells = np.column_stack([np.zeros(3, dtype=int), cols])
            colours = np.array([RED, GREEN, RED])
            for f in (quick, full):
                f.deposit_many(cells, np.array([3.0, 2.0, 1.0]), colours)
        if tick % 23 == 5:  # outflow near a point, then at the average
            near = (0, int(rng.integers(0, 80)))
            for f in (quick, full):
                f.remove(4.0, near=near)
                f.remove(2.5)
        for f in (quick, full):
            f.step(dprime)
        _same(quick, full)
        r0, r1, c0, c1 = quick._live if quick._live is not None else (0, 48, 0, 80)
        smaller += (r1 - r0) * (c1 - c0) < 0.85 * 48 * 80
    assert smaller >= 5  # the shortcut was taken, not only the fallback
    assert quick.substeps == full.substeps


def test_a_write_from_outside_is_followed_after_touch():
    quick, full = _pair(shape=(30, 30))
    for f in (quick, full):
        f.u[1:, :, 20:, :5] = f.u[0][None, :, 20:, :5] * RED[:, None, None, None]
        f.touch()
    for _ in range(40):
        for f in (quick, full):
            f.step(0.093)
        _same(quick, full)
    assert not np.array_equal(quick.u[1, :, 20:, :5], full.u[0, :, 20:, :5] * np.float32(RED[0]))


def test_the_side_buffer_with_the_quiet_box_matches_the_whole_grid():
    faces = [np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], float)]
    normals = face_normals(faces) * -1  # facing the viewer at -z
    buffers = []
    for q in (True, False):
        b = SideBuffer(0.05, 0.004, 3, dtype=np.float32)
        b.field = ColourField(b.field.u.shape[2:], 3, quiet_box=q)
        b.fill(800.0, [0.75, 0.85, 1.0, 1.0])
        b.configure([0.05, 0.1, 0], 0.1, [0.05, 0.2, -1.0], faces, normals)
        buffers.append(b)
    rng = np.random.default_rng(5)
    for tick in range(200):
        points = np.column_stack([rng.uniform(0.02, 0.05, 4), np.full(4, 0.1), np.zeros(4)])
        for b in buffers:
            if tick < 100:
                b.deposit_many(points, np.full(4, 1.5), np.tile(RED, (4, 1)))
            b.field.step(0.093)
        _same(buffers[0].field, buffers[1].field)


def _newell_loop(faces):
    """Newell's method face by face, the reference for the stacked one."""
    out = []
    for f in faces:
        v = np.asarray(f, float)
        w = np.roll(v, -1, axis=0)
        n = np.array(
            [
                np.sum((v[:, 1] - w[:, 1]) * (v[:, 2] + w[:, 2])),
                np.sum((v[:, 2] - w[:, 2]) * (v[:, 0] + w[:, 0])),
                np.sum((v[:, 0] - w[:, 0]) * (v[:, 1] + w[:, 1])),
            ]
        )
        out.append(n / np.linalg.norm(n) if np.linalg.norm(n) > 0 else n)
    return np.array(out)


def _fragments_loop(faces, normals, eye, axis, length):
    """Fragments face by face (seed eq. 3.7), the reference for the stacked ones."""
    rows = []
    for i, f in enumerate(faces):
        if normals[i] @ (np.mean(f, axis=0) - eye) < 0:
            w = f @ axis
            rows.append((i, w.min(), w.max()))
    rows.sort(key=lambda r: (r[1], r[2]))
    table = np.array(rows, float).reshape(-1, 3)
    widths = table[:, 2] - table[:, 1]
    ends = np.cumsum(widths / widths.sum() * length)
    return table[:, 1].min(), widths.sum(), np.column_stack([table, np.r_[0, ends[:-1]], ends])


def _random_body(rng):
    """A tilted liquid prism's side faces: k walls (quads) and a k-gon bottom, mixed sizes."""
    k = int(rng.integers(3, 13))
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    ring = np.stack([np.cos(a), np.zeros(k), np.sin(a)], 1) * rng.uniform(0.02, 0.2)
    tilt = rng.normal(size=(3, 3)) * 0.2 + np.eye(3)
    low, high = ring @ tilt.T, (ring + [0, rng.uniform(0.01, 0.2), 0]) @ tilt.T
    walls = [np.array([low[i], low[(i + 1) % k], high[(i + 1) % k], high[i]])[::-1] for i in range(k)]
    return walls + [low] + [np.array([low[0], low[0], low[0]])]  # and one with no area


def test_stacked_normals_and_fragments_match_face_by_face():
    rng = np.random.default_rng(11)
    for _ in range(200):
        faces = _random_body(rng)
        normals = face_normals(faces)
        assert np.allclose(normals, _newell_loop(faces), rtol=0, atol=1e-12)
        assert not normals[-1].any()
        eye = rng.normal(size=3) * 2
        axis = ws_axis(np.zeros(3), eye)
        got = fragments(faces, normals, eye, axis, math.pi * 0.1)
        want = _fragments_loop(faces, normals, eye, axis, math.pi * 0.1)
        assert got[0] == pytest.approx(want[0], abs=1e-12)
        assert got[1] == pytest.approx(want[1], abs=1e-12)
        assert got[2].shape == want[2].shape
        # The same faces with the same WS ranges and fragment lengths; faces whose w0 tie (a
        # shared vertex) may come in either order, as rounding of the projection has it.
        by_face = [t[np.argsort(t[:, 0])] for t in (got[2], want[2])]
        assert np.array_equal(by_face[0][:, 0], by_face[1][:, 0])
        assert np.allclose(by_face[0][:, 1:3], by_face[1][:, 1:3], rtol=0, atol=1e-12)
        lengths = [t[:, 4] - t[:, 3] for t in by_face]
        assert np.allclose(lengths[0], lengths[1], rtol=0, atol=1e-12)
        assert np.all(np.diff(got[2][:, 1]) >= -1e-12)  # in WS order
        assert np.array_equal(got[2][1:, 3], got[2][:-1, 4]) and got[2][0, 3] == 0


def test_summary_and_images_are_those_of_the_fields_now():
    model = ColourModel(small_scene(), dtype=np.float32)
    model.set_view([0.05, 0.3, -0.8])
    place(model)
    rng = np.random.default_rng(2)
    for tick in range(60):
        if tick % 3 == 0:
            p = [0.01 * rng.normal(), 0.04, 0.01 * rng.normal()]
            model.inflow(
                *as_event(dict(container="tank", position=p, volume=2e-6, colour=RED.tolist(), source="faucet"))
            )
        if tick % 10 == 4:
            model.outflow("cup", 1e-7, position=[0.15, 0.06, 0.0])
        if tick % 2:
            model.step(1 / 120)
        if tick % 15 == 7:
            place(model, tilt=0.3 * rng.random())
        for entry in model.summary():
            field = model.fields(entry.name)["surface"]
            weight, pigment = field.totals()
            assert entry.weight == weight and entry.pigment.tolist() == pigment.tolist()
        for name in ("tank", "cup"):
            fields = model.fields(name)
            surface, side = model.surface(name), model.side(name)
            assert np.array_equal(surface.rgba, fields["surface"].rgba(0))
            assert np.array_equal(surface.mask, fields["surface"].mask)
            assert np.array_equal(side.rgba, fields["side"].rgba(0))
            with pytest.raises(ValueError):
                surface.rgba[0, 0, 0] = 0.5  # handed out again: read-only


def _mask_full(grid: SurfaceGrid, section, holes):
    """mask_for's rule over every cell of the grid (no bounding box), the reference."""
    centres = grid.spacing * (np.arange(grid.n) + 0.5)
    xs, zs = grid.origin[0] + centres, grid.origin[2] + centres
    inside = inside_polygon(xs, zs, section[:, [0, 2]])
    mask = inside.copy()
    for hole in holes:
        mask &= ~inside_polygon(xs, zs, hole[:, [0, 2]])
    return mask if mask.any() else inside


def test_masks_from_the_sections_bounding_box_equal_the_whole_grids():
    rng = np.random.default_rng(4)
    grid = SurfaceGrid(0.1, 0.004, 3)
    for _ in range(300):
        centre = rng.uniform(-1, 1, 3)
        grid.place(centre, 0.0)
        k = int(rng.integers(3, 14))
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(0.002, 0.12, k)  # star-shaped, from slivers to past the grid
        section = np.stack([centre[0] + r * np.cos(a), np.zeros(k), centre[2] + r * np.sin(a)], 1)
        if rng.random() < 0.2:  # vertices on cell centres: the edge cases
            section[:, [0, 2]] = grid.origin[[0, 2]] + grid.spacing * (
                np.round((section[:, [0, 2]] - grid.origin[[0, 2]]) / grid.spacing) + 0.5
            )
        holes = [section[:, :] * [0.4, 1, 0.4] + centre * [0.6, 0, 0.6]] if rng.random() < 0.5 else []
        want = _mask_full(grid, section, holes)
        got = grid.mask_for(section, holes)
        if want.any():
            assert np.array_equal(got, want)
        else:  # a sliver: the cell nearest its centroid
            assert got.sum() == 1
