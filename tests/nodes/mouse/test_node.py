"""The mouse node as a process: Pointer messages in, Pose messages out, bad pointers survived."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from liquidlab.messages import Pointer, View, topics
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.world.rotation import quat_to_matrix

pytestmark = pytest.mark.timeout(60)


def start_mouse(procs, **params):
    """The node in its own process: `liquidlab run mouse --param ...`."""
    return procs.node("mouse", **params)


class Window(Node):
    """Plays the render window: publishes pointer events, hears the poses."""

    kind = "window"

    def __init__(self, **kw):
        super().__init__(**kw)
        self.poses = []
        self.pointer = self.publisher(topics.POINTER)
        self.view = self.publisher(topics.VIEW)
        self.subscribe(topics.POSE, self.poses.append, policy="all")

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(0.02)

    def wait_for_pose(self, predicate, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.spin_once(0.05)
            if self.poses and predicate(self.poses[-1]):
                return self.poses[-1]
        pytest.fail(f"no such pose within {timeout} s; last {self.poses[-1:]}")

    def send(self, x, y, buttons=0, wheel=0.0, keys=()):
        self.pointer.publish(Pointer(x=float(x), y=float(y), buttons=buttons, wheel=wheel, keys=list(keys)))
        self.spin_for(0.03)


@pytest.fixture
def window(procs):
    start_mouse(procs)
    w = Window()
    try:
        # The first pose (sent every second) says the node runs and has subscribed.
        w.wait_for_pose(lambda p: True)
        # Until the hub has passed the node's subscription on to our publisher, pointers are
        # lost: nudge the wheel until the node answers, then put the cup back.
        end = time.monotonic() + 10.0
        while not w.poses[-1].position[1] > 0.305 and time.monotonic() < end:
            w.send(0, 0, wheel=1.0)
            w.spin_for(0.2)
        w.send(0, 0, keys=["r"])
        w.wait_for_pose(lambda p: abs(p.position[1] - 0.30) < 1e-12)
        w.send(0, 0)
        yield w
    finally:
        w.close()


def test_drag_wheel_tilt_and_reset_reach_the_pose(window):
    home = window.poses[-1]
    assert home.target == "cup"
    np.testing.assert_allclose(home.position, [0.05, 0.30, 0.0])  # the scene's cup
    window.send(100, 100)
    window.send(100, 100, buttons=1)
    window.send(140, 130, buttons=1)  # 1 mm per pixel: +4 cm in x, +3 cm in z
    window.send(140, 130, wheel=2.0)  # +2 cm
    p = window.wait_for_pose(lambda p: p.position[1] > 0.31)
    np.testing.assert_allclose(p.position, [0.09, 0.32, 0.03], atol=1e-9)
    window.send(140, 130, buttons=1, keys=["left_shift"])
    window.send(200, 130, buttons=1, keys=["left_shift"])  # 60 px * 0.5 deg: mouth 30 deg right
    p = window.wait_for_pose(lambda p: p.orientation[0] < 0.999)
    axis = quat_to_matrix(p.orientation) @ [0, 1, 0]
    np.testing.assert_allclose(axis, [math.sin(math.pi / 6), math.cos(math.pi / 6), 0], atol=1e-9)
    np.testing.assert_allclose(p.position, [0.09, 0.32, 0.03], atol=1e-9)
    window.send(200, 130, keys=["r"])
    p = window.wait_for_pose(lambda p: p.position[0] < 0.06)
    np.testing.assert_allclose(p.position, [0.05, 0.30, 0.0])
    np.testing.assert_allclose(p.orientation, [1, 0, 0, 0], atol=1e-12)


def test_the_view_sets_the_drag_directions_and_scale(window):
    window.view.publish(
        View(
            eye=np.array([1.0, 0.8, 0.0]),
            target=np.array([0.0, 0.8, 0.0]),
            up=np.array([0.0, 1.0, 0.0]),
            fov_deg=60.0,
            width=800,
            height=600,
        )
    )
    window.spin_for(0.2)
    window.send(300, 300, buttons=1)
    window.send(350, 300, buttons=1)  # right on screen is -z seen from +x
    p = window.wait_for_pose(lambda p: p.position[2] < -0.01)
    scale = 2 * math.tan(math.radians(30)) / 600
    np.testing.assert_allclose(p.position, [0.05, 0.30, -50 * scale], atol=1e-9)


def test_bad_pointers_are_rejected_and_the_node_keeps_going(window):
    window.send(0, 0, buttons=1)
    window.send(float("nan"), 5, buttons=1)  # rejected at decode: not finite
    window.send(10, 0, buttons=1)
    p = window.wait_for_pose(lambda p: p.position[0] > 0.055)
    np.testing.assert_allclose(p.position, [0.06, 0.30, 0.0], atol=1e-9)
    assert all(np.all(np.isfinite(q.position)) for q in window.poses)


def test_a_bad_box_or_target_stops_the_node_with_the_reason(procs):
    proc = start_mouse(procs, box="0,0,0,1")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "parameter 'box': '0,0,0,1' is not six numbers" in out
    proc = start_mouse(procs, target="tank")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "lab.toml: no held container 'tank' (held: cup)" in out


def test_a_click_on_another_held_container_picks_it_and_a_drag_moves_it(procs, scene_file):
    from liquidlab.nodes.render.camera import Camera

    start_mouse(procs, scene=str(scene_file("bench")))
    w, picks = Window(), []
    w.subscribe(topics.PICKED, picks.append, policy="all")
    try:
        w.wait_for_pose(lambda p: True)
        end = time.monotonic() + 10.0  # as in the fixture: until our pointers reach the node
        while not any(p.target == "beaker" and p.position[1] > 0.305 for p in w.poses) and time.monotonic() < end:
            w.send(0, 0, wheel=1.0)
            w.spin_for(0.2)
        assert picks and picks[-1].target == "beaker", "the first held container is picked at the start"
        eye, target = np.array([0.0, 0.35, 1.2]), np.array([0.0, 0.2, 0.0])
        w.view.publish(View(eye=eye, target=target, up=np.array([0.0, 1.0, 0.0]), fov_deg=60.0, width=800, height=600))
        w.spin_for(0.3)
        tube_centre = np.array([0.24, 0.22 + 0.04, 0.12])  # its base and half its 8 cm depth
        x, y = Camera(eye=eye, target=target, fov_deg=60.0).project(tube_centre, 800, 600)[0]
        w.send(x, y)
        w.send(x, y, buttons=1)
        w.send(x + 30, y, buttons=1)
        p = w.wait_for_pose(lambda p: p.target == "tube" and p.position[0] > 0.2401)
        assert p.position[1] == pytest.approx(0.22) and p.position[2] == pytest.approx(0.12)
        end = time.monotonic() + 5.0
        while picks[-1].target != "tube" and time.monotonic() < end:
            w.spin_once(0.05)
        assert picks[-1].target == "tube"
        before = p.position[0]
        w.send(x + 30, y)
        w.send(25, 5, buttons=1)  # a click on nothing keeps the pick: the drag moves the tube back
        w.send(5, 5, buttons=1)
        w.wait_for_pose(lambda q: q.target == "tube" and q.position[0] < before - 1e-4)
        assert picks[-1].target == "tube"
    finally:
        w.close()
