"""A cavity clipped at, just below and just above its top and its bottom, against a hull oracle.

A container filled to its brim has its level exactly at the mouth: the clip there must be the
whole cavity with the mouth as its cap (the liquid surface), for every shape and tilt; a clip at
or below the bottom is empty (no vertices, no faces). The volume oracle is a convex hull of the
points below the plane (`hull_volume_below`), which shares no code with the clip.
"""

import numpy as np
import pytest
from scipy.spatial import QhullError

from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt

SHAPES = ["prism", "frustum", "box", "hull"]
TILTS_DEG = [(0, 0, 0), (0, 0, 35), (12, 0, 0), (0, 25, 0), (30, 15, 40)]
SHIFT = np.array([0.3, 0.7, -0.2])


def _posed(spec, tilt_deg):
    return g.transformed(g.cavity(spec), rotation_from_tilt(*np.radians(tilt_deg)), SHIFT)


def _ends(poly):
    """Heights (m) of interest: the brim (the outflow point: a full container's level), the
    top and bottom vertex, each exactly, a hair (1e-9 of the size) and 1 mm either side (above
    the bottom 1e-6 of the size: the hull oracle cannot take a thinner slab)."""
    y = poly.vertices[:, 1]
    hair = 1e-9 * np.ptp(y)
    out = [y.min(), y.min() - hair, y.min() + 1e3 * hair, y.min() - 1e-3, y.min() + 1e-3]
    for end in (g.outflow_point(poly)[1], y.max()):
        out += [end, end - hair, end + hair, end - 1e-3, end + 1e-3]
    return out


def _closed_volume(body):
    """Volume (m^3) of a closed solid from its faces alone: signed tetrahedra of their fans about
    the vertex mean (positive when every face is counter-clockwise seen from outside)."""
    c = body.vertices.mean(0)
    total = 0.0
    for f in body.faces:
        p = body.vertices[f] - c
        total += sum(np.linalg.det(np.stack([p[0], p[i], p[i + 1]])) for i in range(1, len(p) - 1))
    return total / 6.0


def _area(polygon):
    """Area (m^2) of a planar polygon (K, 3) from its corners alone (Newell's formula)."""
    return 0.5 * np.linalg.norm(np.cross(polygon, np.roll(polygon, -1, 0)).sum(0))


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("tilt", TILTS_DEG)
def test_clip_at_the_ends_is_the_liquid_body_with_its_surface(shape, tilt, shape_specs, hull_volume_below):
    poly = _posed(shape_specs[shape], tilt)
    top = poly.vertices[:, 1].max()
    for y in _ends(poly):
        try:
            want = hull_volume_below(poly, y)
        except (QhullError, ValueError):  # no points below, or flat ones (the bottom face)
            want = 0.0
        body = g.clip_below(poly, y)
        if want == 0.0:
            assert len(body.vertices) == 0 and body.faces == (), f"y = {y}: an empty clip has a body"
            continue
        assert len(body.vertices) >= 4, f"y = {y}: {want} m^3 below, no body"
        assert _closed_volume(body) == pytest.approx(want, rel=1e-9, abs=1e-15)
        assert body.cap is not None, f"{shape} {tilt} at y = {y} (top {top}): no surface"
        surface = body.vertices[body.faces[body.cap]]
        if y < top:  # the plane cuts the cavity: the surface lies on it
            assert np.allclose(surface[:, 1], y, rtol=0, atol=1e-12)
        else:  # brim-full or above: the surface is the mouth
            assert body.cap == body.mouth
            mouth = poly.vertices[poly.faces[poly.mouth]]
            assert _area(surface) == pytest.approx(_area(mouth), rel=1e-12)


@pytest.mark.parametrize("shape", SHAPES)
def test_an_upright_brim_full_surface_is_the_mouth_at_the_level(shape, shape_specs):
    poly = _posed(shape_specs[shape], (0, 0, 0))
    brim = g.outflow_point(poly)[1]
    body = g.clip_below(poly, brim)
    surface = body.vertices[body.faces[body.cap]]
    assert np.allclose(surface[:, 1], brim, rtol=0, atol=1e-12)
    assert g.area_at(poly, brim - 1e-9) == pytest.approx(_area(surface), rel=1e-6)
    # the liquid's sides are every face but the surface: the cavity's walls and its bottom
    sides = g.side_faces_below(poly, brim)
    assert len(sides) == len(poly.faces) - 1


def test_a_closed_solid_clipped_above_its_top_has_its_top_face_as_cap(shape_specs):
    """The outer solid (no mouth) upright: its rim face faces +y, and is the cap."""
    solid = g.transformed(g.outer(shape_specs["prism"]), np.eye(3), SHIFT)
    top = solid.vertices[:, 1].max()
    for y in (top, top + 1e-3):
        body = g.clip_below(solid, y)
        assert body.cap is not None
        assert np.allclose(body.vertices[body.faces[body.cap], 1], top)
