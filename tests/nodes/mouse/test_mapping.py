"""Pointer-to-pose mapping against hand-computed moves and tilts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from liquidlab.nodes.mouse.mapping import PointerMapping, parse_box, pick
from liquidlab.nodes.world.rotation import quat_to_matrix


def mapping(**kw):
    return PointerMapping([0.05, 0.30, 0.0], [0, 0, 0], [-0.3, 0.01, -0.3], [0.3, 0.6, 0.3], **kw)


def drag(m, start, end, keys=()):
    m.update(*start, 0, 0.0, list(keys))
    m.update(*start, 1, 0.0, list(keys))
    return m.update(*end, 1, 0.0, list(keys))


def axis(m):
    """World direction of the container's axis (body +y)."""
    return quat_to_matrix(m.pose()[1]) @ [0.0, 1.0, 0.0]


def test_left_drag_moves_in_the_horizontal_plane_without_a_view():
    m = mapping()
    assert drag(m, (100, 100), (150, 120))
    np.testing.assert_allclose(m.pose()[0], [0.05 + 0.050, 0.30, 0.020], atol=1e-12)
    assert not m.update(170, 130, 0, 0.0, [])  # moving with no button does nothing
    np.testing.assert_allclose(m.pose()[1], [1, 0, 0, 0])


def test_drag_follows_the_camera():
    # Camera on +x looking at -x from 1 m: screen right is world -z, screen down is world +x;
    # the view's scale at its target is 2 * 1 m * tan(30 deg) / 600 px.
    m = mapping()
    m.set_view(eye=[1.0, 0.8, 0.0], target=[0.0, 0.8, 0.0], fov_deg=60.0, height_px=600)
    drag(m, (300, 300), (400, 350))
    scale = 2 * math.tan(math.radians(30)) / 600
    np.testing.assert_allclose(m.pose()[0], [0.05 + 50 * scale, 0.30, -100 * scale], atol=1e-12)


def test_wheel_raises_and_lowers_within_the_box_but_not_with_ctrl():
    m = mapping()
    m.update(0, 0, 0, 2.0, [])
    np.testing.assert_allclose(m.pose()[0], [0.05, 0.32, 0.0], atol=1e-12)
    assert not m.update(0, 0, 0, 3.0, ["left_control"])  # Ctrl + wheel zooms the camera
    m.update(0, 0, 0, -100.0, [])
    np.testing.assert_allclose(m.pose()[0], [0.05, 0.01, 0.0])  # stopped at the box's floor
    drag(m, (0, 0), (10_000, -10_000))
    np.testing.assert_allclose(m.pose()[0], [0.3, 0.01, -0.3])


def test_shift_drag_and_shift_wheel_tilt():
    m = mapping()
    drag(m, (0, 0), (90, 0), keys=["left_shift"])  # 90 px * 0.5 deg/px: mouth 45 deg to the right
    np.testing.assert_allclose(axis(m), [math.sin(math.pi / 4), math.cos(math.pi / 4), 0], atol=1e-12)
    np.testing.assert_allclose(m.pose()[0], [0.05, 0.30, 0.0])  # a tilt does not move the base
    m.update(90, 0, 0, 0.0, ["u"])
    np.testing.assert_allclose(axis(m), [0, 1, 0], atol=1e-12)
    drag(m, (0, 0), (0, 60), keys=["right_shift"])  # down: 30 deg towards the camera (+z)
    np.testing.assert_allclose(axis(m), [0, math.cos(math.pi / 6), math.sin(math.pi / 6)], atol=1e-12)
    m.update(0, 60, 0, 0.0, ["u"])
    m.update(0, 60, 0, 0.0, [])
    m.update(0, 60, 0, 4.0, ["left_shift"])  # 4 steps * 5 deg, mouth to the right
    np.testing.assert_allclose(axis(m), [math.sin(math.radians(20)), math.cos(math.radians(20)), 0], atol=1e-12)


def test_tilt_stops_at_its_limit_and_r_resets():
    m = mapping(max_tilt_deg=120.0)
    drag(m, (0, 0), (100, 0), keys=["left_shift"])
    m.update(260, 0, 1, 0.0, ["left_shift"])  # one step from 50 to 130 deg is not taken
    np.testing.assert_allclose(axis(m)[1], math.cos(math.radians(50)), atol=1e-12)
    for x in range(270, 560, 10):  # small steps stop at the last one within the limit
        m.update(x, 0, 1, 0.0, ["left_shift"])
    assert math.degrees(math.acos(axis(m)[1])) == pytest.approx(120.0, abs=5.0 + 1e-9)
    assert math.degrees(math.acos(axis(m)[1])) <= 120.0 + 1e-9
    m.update(560, 0, 0, -5.0, [])
    m.update(560, 0, 0, 0.0, ["r"])
    np.testing.assert_allclose(m.pose()[0], [0.05, 0.30, 0.0])
    np.testing.assert_allclose(m.pose()[1], [1, 0, 0, 0], atol=1e-12)
    assert not m.update(560, 0, 0, 0.0, ["r"])  # held, not pressed again: nothing new


def test_home_tilt_and_bad_input():
    m = PointerMapping([0, 0.2, 0], [0, 90, 0], [-1, 0, -1], [1, 1, 1])
    np.testing.assert_allclose(axis(m), [-1, 0, 0], atol=1e-12)  # theta = 90: Rz turns +y to -x
    with pytest.raises(ValueError, match="not finite"):
        m.update(float("nan"), 0, 1, 0.0, [])
    np.testing.assert_allclose(m.pose()[0], [0, 0.2, 0])


@pytest.mark.parametrize(
    "text, reason",
    [
        ("1,2,3", "six numbers"),
        ("a,0,0,1,1,1", "six numbers"),
        ("0,0,0,1,nan,1", "six numbers"),
        ("1,0,0,0,1,1", "low corner"),
    ],
)
def test_bad_boxes_are_named(text, reason):
    with pytest.raises(ValueError, match=f"parameter 'box'.*{reason}"):
        parse_box(text)
    np.testing.assert_allclose(parse_box("-1,0,-2,1,2,3")[1], [1, 2, 3])


def test_pick_takes_the_nearest_centre_on_screen_within_reach():
    from liquidlab.nodes.render.camera import Camera

    # Looking down -z from (0, 0.3, 1), 90 deg high at 4:3: x = 400 + 300 X / (1 - Z) px
    camera = Camera(eye=[0.0, 0.3, 1.0], target=[0.0, 0.3, 0.0], fov_deg=90.0)
    centres = {"cup": np.array([0.0, 0.3, 0.0]), "tube": np.array([0.2, 0.3, 0.0]), "behind": np.array([0, 0.3, 2.0])}
    assert pick(400, 300, camera, 800, 600, centres) == "cup"
    assert pick(435, 310, camera, 800, 600, centres) == "tube"  # the tube at x = 460, past the middle
    assert pick(425, 300, camera, 800, 600, centres) == "cup"
    assert pick(400 + 89, 300, camera, 800, 600, {"cup": centres["cup"]}) == "cup"  # 0.15 x 600 = 90 px
    assert pick(400 + 91, 300, camera, 800, 600, {"cup": centres["cup"]}) is None
    assert pick(400, 300, camera, 800, 600, {"behind": centres["behind"]}) is None


def test_a_released_mapping_starts_no_drag_from_its_old_pointer():
    m = mapping()
    m.update(0, 0, 1, 0.0, [])
    m.release()
    assert not m.update(100, 0, 1, 0.0, [])  # a press elsewhere: no jump
    assert m.update(110, 0, 1, 0.0, [])  # the drag goes on from there
    np.testing.assert_allclose(m.pose()[0], [0.06, 0.30, 0.0])
