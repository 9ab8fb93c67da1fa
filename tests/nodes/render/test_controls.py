"""Pointer state and the camera controls (the glfw wiring is tested in test_window.py)."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.render.controls import Controls, key_name


def make():
    return Controls(Camera(eye=[0.0, 0.0, 1.0], target=[0.0, 0.0, 0.0]))


def test_pointer_fields_track_position_buttons_wheel_and_keys():
    ctl = make()
    ctl.cursor(10, 20)
    ctl.button(0, True)
    ctl.button(2, True)
    ctl.button(0, False)
    ctl.scroll(2.0)
    ctl.key("a", True)
    assert ctl.pointer.fields() == {"x": 10.0, "y": 20.0, "buttons": 4, "wheel": 2.0, "keys": ["a"]}
    assert ctl.pointer.take_wheel() == 2.0 and ctl.pointer.wheel == 0.0


def test_left_drag_and_plain_wheel_leave_the_camera_to_the_mouse_node():
    ctl = make()
    ctl.button(0, True)
    ctl.cursor(50, 0)
    ctl.scroll(3.0)
    np.testing.assert_allclose(ctl.camera.eye, [0.0, 0.0, 1.0])


def test_middle_drag_orbits_and_ctrl_wheel_zooms():
    ctl = make()
    ctl.button(2, True)
    ctl.cursor(30, 0)
    assert ctl.camera.eye[0] == pytest.approx(-np.sin(0.3))
    ctl.key("left_control", True)
    ctl.scroll(1.0)
    assert np.linalg.norm(ctl.camera.eye) == pytest.approx(0.9)


def test_keys_orbit_and_zoom():
    ctl = make()
    ctl.key("up", True)
    assert ctl.camera.eye[1] == pytest.approx(np.sin(0.05))
    ctl.key("page_down", True)
    assert np.linalg.norm(ctl.camera.eye) == pytest.approx(1 / 0.9)
    ctl.key("page_down", False)
    assert "page_down" not in ctl.pointer.keys


def test_glfw_key_names():
    import glfw

    assert key_name(glfw.KEY_PAGE_UP) == "page_up" and key_name(glfw.KEY_A) == "a"
    assert key_name(-12345) == "key_-12345"
