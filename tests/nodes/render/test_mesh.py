"""The renderer's pure geometry: view cosines, opacity, fans, fragment mapping, half-planes."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.nodes.render import mesh
from liquidlab.nodes.world.geometry import Polyhedron


def test_cosines_tell_front_from_back():
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    centroids = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0]])
    cos = mesh.view_cosines(normals, centroids, np.array([0.5, 0.5, 3.0]))
    np.testing.assert_allclose(cos, [-1.0, 1.0])  # the face turned to the eye is the front


def test_opacity_is_least_face_on_and_most_at_grazing_angles():
    np.testing.assert_allclose(mesh.opacity(np.array([-1.0, 0.0, 1.0, -0.5]), 0.1, 0.7), [0.1, 0.7, 0.1, 0.4])


def test_fan_gives_the_triangles_of_the_chosen_faces_in_order():
    # A pentagonal pyramid: the base (5 corners, 3 triangles) and 5 triangular sides.
    ring = [[np.cos(a), 0.0, np.sin(a)] for a in np.linspace(0, 2 * np.pi, 6)[:-1]]
    verts = np.array(ring + [[0.0, 1.0, 0.0]])
    faces = [np.arange(5)[::-1]] + [np.array([k, (k + 1) % 5, 5]) for k in range(5)]
    poly = Polyhedron(verts, faces)
    tris, owner = mesh.fan(poly, [2, 0])
    assert tris.shape == (12, 3)
    np.testing.assert_array_equal(owner, [2] * 3 + [0] * 9)
    np.testing.assert_allclose(tris[:3], verts[[1, 2, 5]])
    base = tris[3:].reshape(-1, 3, 3)
    area = sum(0.5 * np.linalg.norm(np.cross(t[1] - t[0], t[2] - t[0])) for t in base)
    assert area == pytest.approx(2.5 * np.sin(2 * np.pi / 5))
    assert mesh.fan(poly, [])[0].shape == (0, 3)


def test_fragment_uv_maps_each_face_onto_its_fragment():
    # Two faces along WS (= x): [0, 1] gets the buffer's [0, 0.3] m and [1, 3] its
    # [0.3, 0.9] m, of a 1.2 m wide buffer; v runs down from the level at y = 0.5.
    rows = np.array([[0, 0.0, 1.0, 0.0, 0.3], [1, 1.0, 3.0, 0.3, 0.9]])
    points = np.array([[0.0, 0.5, 0.0], [0.5, 0.5, 0.0], [1.0, 0.2, 0.0], [2.0, 0.2, 0.0], [3.0, 0.5, 0.0]])
    uv = mesh.fragment_uv(points, rows[[0, 0, 1, 1, 1]], np.array([1.0, 0.0, 0.0]), 0.5, 1.2, 0.6)
    np.testing.assert_allclose(uv, [[0, 0], [0.125, 0], [0.25, 0.5], [0.5, 0.5], [0.75, 0]])


def test_half_planes_contain_the_polygon_whatever_its_winding():
    ring = np.array([[np.cos(a), 0.3, np.sin(a)] for a in np.linspace(0, 2 * np.pi, 9)[:-1]])
    pts = np.array([[0.0, 0.0], [0.9, 0.0], [0.8, 0.8], [0.0, -1.05]])
    for poly in (ring, ring[::-1]):
        np.testing.assert_array_equal(mesh.inside(mesh.half_planes(poly), pts), [True, True, False, False])
    # The octagon's apothem is cos(pi/8) = 0.924: 0.9 towards an edge's middle is 0.024 inside.
    near = np.array([[0.0, 0.0], [0.9 * np.cos(np.pi / 8), 0.9 * np.sin(np.pi / 8)]])
    np.testing.assert_array_equal(mesh.inside(mesh.half_planes(ring), near, margin=0.02), [True, True])
    np.testing.assert_array_equal(mesh.inside(mesh.half_planes(ring), near, margin=0.03), [True, False])


def test_grid_triangles_cover_the_grid_once_and_sorting_is_far_to_near():
    tris = mesh.grid_triangles(3, 4)
    assert tris.shape == (12, 3) and set(tris.ravel()) == set(range(12))
    order = mesh.far_to_near(np.array([[0, 0, 1.0], [0, 0, 5.0], [0, 0, 3.0]]), np.zeros(3))
    np.testing.assert_array_equal(order, [1, 2, 0])
