"""A real glfw window under Xvfb: it draws the scene and answers pointer events."""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys

import numpy as np
import pytest

from liquidlab.launch.runner import child_setup

pytestmark = [
    pytest.mark.window,
    pytest.mark.gl,
    pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not on PATH"),
]


@pytest.fixture
def display(monkeypatch):
    """An Xvfb server on a display number it picks itself (-displayfd); killed afterwards."""
    read_end, write_end = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_end), "-screen", "0", "320x240x24", "-nolisten", "tcp"],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=child_setup(os.getpid()),
    )  # dies with pytest
    os.close(write_end)
    try:
        ready, _, _ = select.select([read_end], [], [], 10.0)
        number = os.read(read_end, 16).decode().strip() if ready else ""
        if not number.isdigit():
            pytest.skip("Xvfb did not report a display number")
        monkeypatch.setenv("DISPLAY", f":{number}")
        yield f":{number}"
    finally:
        os.close(read_end)
        server.terminate()
        server.wait(timeout=10)


# The window runs in a child process, as in the render node: libglvnd refuses a GLX context
# on a thread that already has an EGL one current, as this test process has (the gl fixture).
CHILD = r"""
import json, sys, time
import numpy as np
import glfw
from liquidlab.messages import ContainerState
from liquidlab.nodes.world.scene import ContainerSpec
from liquidlab.nodes.render import controls, gl
from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.render.container import ContainerModel
from liquidlab.nodes.render.scene import Scene, config

W, H = 96, 72
surface = gl.create("window", W, H)
camera = Camera(eye=(0.0, 0.1, 0.8), target=(0.0, 0.1, 0.0), fov_deg=40.0)
scene = Scene(surface.ctx, W, H, config("glass", floor=False), camera)
scene.add_container(ContainerModel.from_spec(ContainerSpec(name="tank", shape="box", size=(0.2, 0.2),
                                                           height=0.2, volume_ml=1000.0)))
zero = np.zeros(3)
scene.update_containers([ContainerState(name="tank", base=zero, centre=zero, orientation=np.array([1.0, 0, 0, 0]),
                                        tilt=zero, volume=1e-3, level=0.0, level_y=0.15, max_volume=0.0,
                                        outflow_point=zero)])
scene.update_surface("tank", np.tile(np.float32([1, 0, 0, 1]), (80, 80, 1)), np.ones((80, 80), bool),
                     [-0.1185, 0.15, -0.1185], 0.003)
scene.render(surface.ctx.screen)
shot = np.frombuffer(surface.ctx.screen.read(components=3), np.uint8).reshape(H, W, 3)[::-1]
x, y = camera.project([0.0, 0.1, 0.104], W, H)[0].astype(int)
surface.swap()

ctl = controls.Controls(camera)
controls.attach(surface.window, ctl)

def move(x, y):
    # glfw ignores the motion event at the spot it warped to last (it takes that as its own
    # doing), so warp to (x, y), then one pixel on: the event at (x, y) is then reported.
    glfw.set_cursor_pos(surface.window, x, y)
    glfw.set_cursor_pos(surface.window, x + 1, y)
    deadline = time.monotonic() + 2.0
    while (ctl.pointer.x, ctl.pointer.y) != (x, y) and time.monotonic() < deadline:
        glfw.poll_events()
        time.sleep(0.01)

move(20, 30)
first = [ctl.pointer.x, ctl.pointer.y, ctl.events]
eye = camera.eye.copy()
ctl.button(2, True)  # middle button held: a drag orbits the camera
move(60, 30)
print(json.dumps({"mode": surface.mode, "tank": shot[y, x].tolist(), "corner": shot[2, 2].tolist(),
                  "first": first, "pointer": ctl.pointer.fields(), "eye": eye.tolist(),
                  "eye_after": camera.eye.tolist(), "target": camera.target.tolist()}))
scene.release()
surface.close()
"""


def test_window_draws_the_scene_and_answers_the_pointer(display):
    run = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["mode"] == "window"
    assert got["tank"][0] > 200 and got["tank"][1] < 60, got["tank"]  # red liquid behind glass
    assert max(got["corner"]) < 60, got["corner"]  # the dark background
    assert got["first"][:2] == [20, 30] and got["first"][2] > 0  # the cursor callback ran
    assert got["pointer"]["x"] == 60 and got["pointer"]["buttons"] == 4
    eye, after, target = (np.array(got[k]) for k in ("eye", "eye_after", "target"))
    assert np.linalg.norm(after - target) == pytest.approx(np.linalg.norm(eye - target))
    assert abs(after[0] - eye[0]) > 0.1  # the drag turned the camera


@pytest.mark.skipif(shutil.which("xwininfo") is None, reason="xwininfo (x11-utils) is not on PATH")
def test_the_window_title_names_the_container_the_mouse_picked(display, procs):
    """The render node in a window under Xvfb; its title, read from the X server, follows
    `/input/picked`."""
    import time

    from liquidlab.messages import Picked, topics
    from liquidlab.nodes.runtime.node import Node

    procs.node("render", mode="window", width="96", height="72")
    picker = Node(name="picker")
    try:
        picked = picker.publisher(topics.PICKED)
        titles = ""
        for target in ("tube", "beaker"):
            picked.publish(Picked(target=target))  # latched: the hub hands it to the node
            end = time.monotonic() + 30
            while f'"liquidlab: moving {target}"' not in titles and time.monotonic() < end:
                picker.spin_once(0.2)
                tree = subprocess.run(["xwininfo", "-root", "-tree"], capture_output=True, text=True, timeout=10)
                titles = tree.stdout
            assert f'"liquidlab: moving {target}"' in titles, titles
    finally:
        picker.close()
