"""The camera's matrices, projection, orbit and zoom."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.nodes.render.camera import Camera


def test_target_projects_to_the_image_centre_and_up_is_up():
    cam = Camera(eye=[0.3, 0.4, 0.9], target=[0.0, 0.1, 0.0])
    centre, above = cam.project([[0.0, 0.1, 0.0], [0.0, 0.2, 0.0]], 640, 480)
    np.testing.assert_allclose(centre, [320.0, 240.0], atol=1e-9)
    assert above[1] < centre[1]


def test_view_puts_the_eye_at_the_origin_looking_down_minus_z():
    cam = Camera(eye=[1.0, 2.0, 3.0], target=[0.0, 0.0, 0.0])
    v = cam.view()
    np.testing.assert_allclose(v @ [1.0, 2.0, 3.0, 1.0], [0, 0, 0, 1], atol=1e-12)
    ahead = v @ [0.0, 0.0, 0.0, 1.0]
    np.testing.assert_allclose(ahead[:3], [0, 0, -np.sqrt(14.0)], atol=1e-12)


def test_orbit_keeps_the_distance_and_stops_short_of_the_pole():
    cam = Camera(eye=[0.0, 0.0, 1.0], target=[0.0, 0.0, 0.0])
    cam.orbit(np.pi / 2, 0.0)
    np.testing.assert_allclose(cam.eye, [1.0, 0.0, 0.0], atol=1e-12)
    cam.orbit(0.0, 3.0)
    assert np.linalg.norm(cam.eye) == pytest.approx(1.0)
    assert 0.99 < cam.eye[1] < 1.0


def test_zoom_scales_the_distance_within_limits():
    cam = Camera(eye=[0.0, 0.0, 1.0], target=[0.0, 0.0, 0.0])
    cam.zoom(0.5)
    np.testing.assert_allclose(cam.eye, [0.0, 0.0, 0.5])
    cam.zoom(1e-6)
    assert np.linalg.norm(cam.eye) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="zoom"):
        cam.zoom(-1.0)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="eye"):
        Camera(eye=[0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match="fov_deg"):
        Camera(fov_deg=180.0)


def test_view_fields_match_the_view_message():
    cam = Camera(eye=[0.0, 0.5, 1.0], target=[0.0, 0.1, 0.0], fov_deg=50.0)
    assert cam.view_fields(640, 480) == {
        "eye": [0.0, 0.5, 1.0],
        "target": [0.0, 0.1, 0.0],
        "up": [0.0, 1.0, 0.0],
        "fov_deg": 50.0,
        "width": 640,
        "height": 480,
    }


def test_the_matrix_follows_every_change_of_the_view_in_place_or_not():
    """It is kept between frames: an eye moved in place, an orbit, a new fov or aspect each
    give the matrix made from scratch."""
    cam = Camera()
    first = cam.matrix(1.5)
    first[0, 0] = 99.0  # a caller's copy: the kept matrix is not changed through it
    aspect = [1.5]
    changes = (
        lambda: None,
        lambda: cam.eye.__setitem__(0, 0.3),
        lambda: cam.target.__setitem__(1, 0.1),
        lambda: cam.orbit(0.2, 0.1),
        lambda: setattr(cam, "fov_deg", 30.0),
        lambda: aspect.__setitem__(0, 0.75),
    )
    for change in changes:
        change()
        np.testing.assert_array_equal(cam.matrix(aspect[0]), cam.projection(aspect[0]) @ cam.view())
