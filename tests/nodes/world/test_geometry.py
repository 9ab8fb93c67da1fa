"""Geometry against independent oracles: pyvista clipping, scipy hulls, Gauss quadrature."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt
from liquidlab.nodes.world.scene import ContainerSpec

SHAPES = ["prism", "frustum", "box", "hull"]
TILTS_DEG = [(0, 0, 0), (10, 0, 0), (0, 25, 0), (30, 15, 40), (-45, 20, 10), (0, 70, 0), (80, -30, 5)]


def world_cavity(spec, tilt_deg):
    R = rotation_from_tilt(*np.radians(tilt_deg))
    return g.transformed(g.cavity(spec), R, np.array([0.3, 0.7, -0.2]))


def test_heights(poly, n=9):
    """n plane heights spread over the solid, each > 1e-5 m away from any vertex height."""
    ys = np.sort(poly.vertices[:, 1])
    out = []
    for y in np.linspace(ys[0], ys[-1], n + 2)[1:-1]:
        while np.abs(ys - y).min() < 1e-5:
            y += 3e-5
        out.append(y)
    return out


test_heights.__test__ = False  # a helper, not a test


def pyvista_oracle(poly, y):
    import pyvista as pv

    faces = np.concatenate([[len(f), *f] for f in poly.faces])
    # Polygon faces as they are: triangulating first made VTK miss by 1e-9 on one slice.
    mesh = pv.PolyData(poly.vertices, faces)
    clipped = mesh.clip_closed_surface(normal=(0, -1, 0), origin=(0, y, 0), tolerance=1e-12)
    return clipped.volume


def shoelace(p):
    """Signed area of a polygon (K, 3) seen from above (+y): positive when counter-clockwise."""
    x, z = p[:, 0], p[:, 2]
    return 0.5 * np.sum(z * np.roll(x, -1) - x * np.roll(z, -1))


def gauss_volume(poly, y):
    """Integral of the section area up to y: A is quadratic between vertex heights, so 2-point
    Gauss-Legendre on each piece is exact."""
    ys = np.unique(poly.vertices[:, 1])
    knots = np.concatenate([ys[ys < y], [y]])
    total = 0.0
    for a, b in zip(knots[:-1], knots[1:]):
        m, h = 0.5 * (a + b), 0.5 * (b - a) / np.sqrt(3)
        total += 0.5 * (b - a) * (shoelace(g.section(poly, m - h)) + shoelace(g.section(poly, m + h)))
    return total


@pytest.mark.parametrize("shape", SHAPES)
def test_volume_matches_pyvista_and_hull_oracles(shape, shape_specs, hull_volume_below):
    worst = 0.0
    for tilt in TILTS_DEG:
        poly = world_cavity(shape_specs[shape], tilt)
        for y in test_heights(poly):
            v = g.volume_below(poly, y)
            for oracle in (hull_volume_below(poly, y), pyvista_oracle(poly, y)):
                worst = max(worst, abs(v - oracle) / oracle)
    assert worst <= 1e-10


@pytest.mark.parametrize("shape", SHAPES)
def test_volume_matches_gauss_quadrature_of_the_section(shape, shape_specs):
    for tilt in TILTS_DEG[::2]:
        poly = world_cavity(shape_specs[shape], tilt)
        for y in test_heights(poly, 5):
            assert g.volume_below(poly, y) == pytest.approx(gauss_volume(poly, y), rel=1e-10)


@pytest.mark.parametrize("shape", SHAPES)
def test_area_is_the_section_area_and_the_section_is_ccw_from_above(shape, shape_specs):
    for tilt in TILTS_DEG:
        poly = world_cavity(shape_specs[shape], tilt)
        for y in test_heights(poly, 5):
            sec = g.section(poly, y)
            assert np.allclose(sec[:, 1], y)
            assert shoelace(sec) > 0
            assert g.area_at(poly, y) == pytest.approx(shoelace(sec), rel=1e-10)


def test_upright_prism_volume_and_area_are_analytic():
    spec = ContainerSpec("p", shape="prism", sides=8, radius=0.1, height=0.2)
    base_area = 0.5 * 8 * 0.1**2 * np.sin(2 * np.pi / 8)
    poly = g.cavity(spec)
    assert g.volume_below(poly, 0.07) == pytest.approx(base_area * 0.07, rel=1e-13)
    assert g.area_at(poly, 0.07) == pytest.approx(base_area, rel=1e-13)
    assert g.volume_below(poly, 5.0) == pytest.approx(base_area * 0.2, rel=1e-13)
    assert g.volume_below(poly, -1.0) == 0.0
    assert len(g.section(poly, 0.5)) == 0


@pytest.mark.parametrize("shape", SHAPES)
def test_clip_below_is_a_closed_solid_with_the_cap_last(shape, shape_specs):
    poly = world_cavity(shape_specs[shape], (30, 15, 40))
    y = test_heights(poly, 3)[1]
    clipped = g.clip_below(poly, y)
    assert clipped.cap == len(clipped.faces) - 1
    cap = clipped.vertices[clipped.faces[clipped.cap]]
    assert np.allclose(cap[:, 1], y)
    assert ConvexHull(clipped.vertices).volume == pytest.approx(g.volume_below(poly, y), rel=1e-10)
    # Outward, counter-clockwise faces: the divergence-theorem volume is positive and equal.
    assert g.volume_below(clipped, 1e3) == pytest.approx(g.volume_below(poly, y), rel=1e-10)
    assert g.section(clipped, y - 1e-4).shape == g.section(poly, y - 1e-4).shape


@pytest.mark.parametrize("shape", SHAPES)
def test_faces_are_planar_outward_and_the_mouth_is_the_top(shape, shape_specs):
    spec = shape_specs[shape]
    poly = g.cavity(spec)
    n, d = g.planes(poly)
    inside = poly.vertices.mean(0)
    assert (n @ inside < d).all()
    for f, ni, di in zip(poly.faces, n, d):
        assert np.allclose(poly.vertices[f] @ ni, di, atol=1e-12)
    assert np.allclose(n[poly.mouth], [0, 1, 0])
    top = poly.vertices[poly.faces[poly.mouth], 1]
    assert np.allclose(top, poly.vertices[:, 1].max())
    assert ConvexHull(poly.vertices).volume == pytest.approx(g.volume_below(poly, 1.0), rel=1e-12)


@pytest.mark.parametrize("shape", SHAPES)
def test_outer_solid_is_the_cavity_grown_by_the_thickness(shape, shape_specs):
    spec = shape_specs[shape]
    cav, out = g.cavity(spec), g.outer(spec)
    n, d = g.planes(cav)
    # Every outer vertex lies on the rim plane or on a cavity plane pushed out by thickness.
    slack = out.vertices @ n.T - d
    assert (slack <= spec.thickness + 1e-12).all()
    on_pushed = np.isclose(slack, spec.thickness, atol=1e-12)
    on_pushed[:, cav.mouth] = np.isclose(slack[:, cav.mouth], 0, atol=1e-12)
    assert (on_pushed.sum(1) >= 3).all()
    assert g.volume_below(out, 1.0) > g.volume_below(cav, 1.0)


def test_outer_prism_volume_is_analytic():
    spec = ContainerSpec("p", shape="prism", sides=8, radius=0.1, height=0.2, thickness=0.01)
    r_out = 0.1 + 0.01 / np.cos(np.pi / 8)
    expect = 0.5 * 8 * r_out**2 * np.sin(2 * np.pi / 8) * 0.21
    assert g.volume_below(g.outer(spec), 1.0) == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("sides", [8, 32])
@pytest.mark.parametrize("axis", ["phi", "theta"])
def test_tilted_prism_capacity_follows_the_cylinder_formula(sides, axis):
    h, r = 0.07, 0.025
    spec = ContainerSpec("b", shape="prism", sides=sides, radius=r, height=h)
    full = g.volume_below(g.cavity(spec), 1.0)
    for deg in (5, 10, 20, 30, 40):
        tilt = (deg, 0, 0) if axis == "phi" else (0, deg, 0)
        poly = world_cavity(spec, tilt)
        assert g.capacity(poly) / full == pytest.approx((h - r * np.tan(np.radians(deg))) / h, rel=1e-3)


def test_outflow_point_is_the_lowest_mouth_vertex(shape_specs):
    poly = world_cavity(shape_specs["frustum"], (0, 30, 0))
    F = g.outflow_point(poly)
    mouth = poly.vertices[poly.faces[poly.mouth]]
    assert F[1] == mouth[:, 1].min()
    assert g.capacity(poly) == g.volume_below(poly, F[1])


def test_enclosing_sphere_holds_every_vertex(shape_specs):
    for spec in shape_specs.values():
        c, r = g.enclosing_sphere(spec)
        d = np.linalg.norm(g.cavity(spec).vertices - c, axis=1)
        assert d.max() == pytest.approx(r)
    spec = ContainerSpec("p", shape="prism", radius=0.1, height=0.2)
    c, r = g.enclosing_sphere(spec)
    assert np.allclose(c, [0, 0.1, 0]) and r == pytest.approx(np.hypot(0.1, 0.1))


@pytest.mark.parametrize(
    "points, reason",
    [
        ([(0, 0, 0), (1, 0, 0), (0, 0, 1)], "at least 4"),
        ([(0, 0, 0), (1, 0, 0), (0, 0, 1), (1, 0, 1)], "flat"),
        ([(0, 0, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0), (1, 1, 0), (0, 1, 1), (0.2, 0.5, 0.2)], "not on the convex hull"),
        ([(0, 0, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0), (1, 0.9, 0), (0, 0.8, 1)], "mouth"),
    ],
)
def test_bad_hulls_are_rejected_with_a_reason(points, reason):
    with pytest.raises(g.HullError, match=reason):
        g.hull_faces(points)


@pytest.mark.parametrize("turn", [1, -1])
def test_clamp_into_keeps_inside_points_and_moves_outside_ones_just_inside(turn):
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])[::turn]
    points = np.array([[0.5, 0.5], [2.0, 0.5], [-1.0, -1.0], [0.5, 1.5]])
    out = g.clamp_into(square, points, inset=1e-3)
    np.testing.assert_array_equal(out[0], [0.5, 0.5])
    np.testing.assert_allclose(out[1], [1.0 - 1e-3, 0.5])
    np.testing.assert_allclose(out[2], [1e-3 / np.sqrt(2)] * 2)
    assert ((out > 0) & (out < 1)).all()


@pytest.mark.parametrize("shape", SHAPES)
def test_volume_profile_is_the_hull_oracle_at_every_height(shape, shape_specs, hull_volume_below):
    """The piecewise-cubic profile against the convex-hull volume and the section's shoelace
    area, at heights between, near and outside the vertex heights."""
    worst_v = worst_a = 0.0
    for tilt in TILTS_DEG:
        poly = world_cavity(shape_specs[shape], tilt)
        below = g.volume_profile(poly)
        ys = poly.vertices[:, 1]
        heights = [*test_heights(poly, 15), ys.min() + 1e-4, ys.max() - 1e-4]
        for y in heights:
            v, a = below(y)
            worst_v = max(worst_v, abs(v - hull_volume_below(poly, y)) / g.volume_below(poly, ys.max()))
            worst_a = max(worst_a, abs(a - shoelace(g.section(poly, y))) / max(a, 1e-6))
        assert below(ys.min() - 0.01) == (0.0, 0.0)
        assert below(ys.max() + 0.01)[0] == pytest.approx(hull_volume_below(poly, ys.max() + 0.01), rel=1e-12)
    assert worst_v <= 1e-12 and worst_a <= 1e-9


def test_face_planes_and_centroids_are_each_faces_own_far_from_the_origin_too():
    """One pass over every face gives each face's plane and centroid as a face alone does:
    against scipy's hull equations (an independent oracle) and the mean of its corners, for
    solids near the origin and moved a kilometre away and turned (a pose moves every face's
    plane)."""
    frustum = ContainerSpec("f", shape="frustum", sides=12, radius=0.05, top_radius=0.08, height=0.1, thickness=0.004)
    box = ContainerSpec("b", shape="box", size=(0.1, 0.06), height=0.05, tilt_deg=(10.0, 0.0, 5.0))
    rotation = rotation_from_tilt(0.3, -0.5, 0.2)
    bodies = [g.cavity(box), g.outer(frustum), g.clip_below(g.cavity(frustum), 0.04)]
    for poly in bodies + [g.transformed(b, rotation, [1000.0, 2.0, -700.0]) for b in bodies]:
        normals, offsets = g.planes(poly)
        hull = ConvexHull(poly.vertices)
        for k, f in enumerate(poly.faces):
            centroid = poly.vertices[f].mean(axis=0)
            np.testing.assert_allclose(g.face_centroids(poly)[k], centroid, rtol=0, atol=1e-12)
            match = hull.equations[np.argmax(hull.equations[:, :3] @ normals[k])]
            np.testing.assert_allclose(normals[k], match[:3], rtol=0, atol=1e-9)
            assert offsets[k] == pytest.approx(-match[3], abs=1e-9 * max(1.0, abs(match[3])))
            scale = 1e-9 * max(1.0, abs(offsets[k]))
            assert np.abs(poly.vertices[f] @ normals[k] - offsets[k]).max() < scale  # its corners on it
            assert (poly.vertices @ normals[k] <= offsets[k] + scale).all()  # the solid inside it
            assert normals[k] @ (centroid - poly.vertices.mean(axis=0)) > 0  # outward
    assert g.planes(g.Polyhedron(np.zeros((0, 3)), ()))[0].shape == (0, 3)
