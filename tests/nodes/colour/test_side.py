"""The DCS side buffer: WS axis, front faces, fragments (seed eq. 3.7), deposits, diffusion."""

import math

import numpy as np
import pytest

from liquidlab.nodes.colour.side import SideBuffer, face_normals, fragments, front_facing, ws_axis


def prism_body(k=8, radius=0.1, bottom=0.0, level=0.08, phase=0.3):
    """Side faces of a liquid prism (walls and bottom, no top), counter-clockwise from outside."""
    a = phase + 2 * np.pi * np.arange(k) / k
    ring = np.stack([radius * np.cos(a), np.zeros(k), radius * np.sin(a)], 1)
    low, high = ring + [0, bottom, 0], ring + [0, level, 0]
    walls = [np.array([low[i], low[(i + 1) % k], high[(i + 1) % k], high[i]])[::-1] for i in range(k)]
    return walls + [low.copy()]


def test_ws_axis_is_plus_x_for_a_view_along_plus_z_and_always_horizontal_and_perpendicular():
    assert np.allclose(ws_axis([0, 0.1, 0], [0, 0.4, -1.0]), [1, 0, 0])
    rng = np.random.default_rng(0)
    for _ in range(20):
        c, eye = rng.normal(size=3), rng.normal(size=3) * 3
        a = ws_axis(c, eye)
        s = c - eye
        assert a[1] == 0 and np.isclose(np.linalg.norm(a), 1)
        assert abs(a @ np.array([s[0], 0, s[2]])) < 1e-12
    assert np.allclose(ws_axis([0, 0, 0], [0, 2.0, 0]), [1, 0, 0])  # straight down: fallback


def test_newell_normals_of_the_prism_point_outwards():
    faces = prism_body()
    normals = face_normals(faces)
    for f, n in zip(faces[:-1], normals[:-1]):
        centroid = f.mean(axis=0)
        assert n @ np.array([centroid[0], 0, centroid[2]]) > 0
    assert np.allclose(normals[-1], [0, -1, 0])


def test_fragments_follow_seed_eq_3_7_for_a_view_along_plus_z():
    faces = prism_body()
    normals = face_normals(faces)
    eye = np.array([0.02, 0.3, -1.5])
    axis = ws_axis(np.array([0, 0.04, 0]), eye)
    assert np.allclose(axis, [1, 0, 0], atol=0.02)
    length = math.pi * 0.1
    origin, width, table = fragments(faces, normals, eye, axis, length)
    # Independent oracle: front faces by the sign test, widths from the vertices' WS coordinate.
    front = [i for i, f in enumerate(faces) if normals[i] @ (f.mean(axis=0) - eye) < 0]
    assert sorted(table[:, 0].astype(int)) == front
    assert len(faces) - 1 not in front  # the bottom is hidden from above
    w = {i: faces[i] @ axis for i in front}
    widths = {i: w[i].max() - w[i].min() for i in front}
    order = sorted(front, key=lambda i: w[i].min())
    assert list(table[:, 0].astype(int)) == order
    expected = np.array([widths[i] / sum(widths.values()) * length for i in order])
    assert np.allclose(table[:, 4] - table[:, 3], expected)
    assert table[0, 3] == 0 and table[-1, 4] == pytest.approx(length)
    assert np.allclose(table[1:, 3], table[:-1, 4])
    assert origin == pytest.approx(min(w[i].min() for i in front))
    assert width == pytest.approx(sum(widths.values()))


def test_the_bottom_is_a_front_face_only_from_below():
    faces = prism_body()
    normals = face_normals(faces)
    assert len(faces) - 1 in front_facing(faces, normals, np.array([0.0, -1.0, -1.0]))
    assert len(faces) - 1 not in front_facing(faces, normals, np.array([0.0, 1.0, -1.0]))


def make_buffer(eye=(0.0, 0.3, -1.5)):
    faces = prism_body()
    b = SideBuffer(radius=0.1, spacing=0.005, layers=3, dtype=np.float64)
    b.fill(300.0, [0.2, 0.4, 0.8, 1.0])
    assert b.configure(np.array([0, 0.04, 0]), 0.08, np.array(eye), faces, face_normals(faces))
    return b


def test_buffer_is_pi_r_square_and_inflow_lands_in_the_top_row_at_its_ws_column():
    b = make_buffer()
    assert b.n == math.ceil(math.pi * 0.1 / 0.005)
    # Seen along +z the front faces tile their WS range edge to edge, so u is linear in x.
    assert np.allclose(b.table[1:, 1], b.table[:-1, 2])
    for fraction in (0.001, 0.2, 0.5, 0.77, 0.999):
        x = b.origin + fraction * b.width
        p = np.array([x, 0.08, 0.0])
        u = (x - b.origin) / b.width * b.length
        assert b.column_of(p) == min(int(u // b.spacing), b.n - 1)
    before = b.field.u.copy()
    b.deposit(np.array([0.05, 0.08, -0.02]), 2.0, [1, 0, 0, 1])
    changed = np.argwhere(b.field.u[0] != before[0])
    assert changed.tolist() == [[0, 0, b.column_of([0.05, 0, 0])]]


def test_closed_top_conserves_and_the_seed_side_stencil_leaks():
    b = make_buffer()
    b.deposit(np.array([0.0, 0.08, 0.0]), 50.0, [1, 0, 0, 1])
    total = b.field.totals()[0]
    for _ in range(200):
        b.field.step(0.4)
    assert b.field.totals()[0] == pytest.approx(total, rel=1e-13)
    row_sums = b.field.u[0].sum(axis=(0, 2))
    assert row_sums[0] > row_sums[-1]  # the dye entered at the top and spreads down
    leaky = make_buffer()
    leaky.deposit(np.array([0.0, 0.08, 0.0]), 1.0, [1, 0, 0, 1])  # wakes the resting field
    for _ in range(50):
        leaky.field.step(0.1, "seed_side")
    assert leaky.field.totals()[0] < 0.9 * 301.0


def test_no_front_face_with_width_means_no_buffer():
    b = SideBuffer(radius=0.1, spacing=0.005, layers=3)
    face = [np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0]], float)]
    # Seen from behind its normal (0, 0, 1): a back face.
    assert not b.configure(np.zeros(3), 0.1, np.array([0, 0, -1.0]), face, face_normals(face))
