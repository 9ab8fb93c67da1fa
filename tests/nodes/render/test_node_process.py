"""The render node as a process (headless EGL): a still scene is not drawn again.

The liquid and colour nodes of a still scene re-send their unchanged state as keep-alives; a
frame is drawn (and `/render/frame` published) only when something that is shown changes.
"""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.messages import Pose, topics
from liquidlab.nodes.render import gl
from liquidlab.nodes.runtime import client
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(120)

IDLE = "launch/scenes/idle.toml"


@pytest.fixture(scope="module", autouse=True)
def egl():
    try:
        gl.create("headless", 16, 16).close()
    except gl.GLUnavailable as exc:
        pytest.skip(str(exc))


def test_keep_alives_of_a_still_scene_draw_nothing_and_a_change_draws_a_frame(procs, graph):
    procs.node("liquid", scene=IDLE)
    procs.node("colour")
    procs.node("render", mode="headless", width=160, height=120)
    probe = Node(name="probe")
    frames, states = [], []
    probe.subscribe(topics.FRAME, frames.append, policy="all")
    probe.subscribe(topics.CONTAINERS, states.append, policy="all")
    pose = probe.publisher(topics.POSE)
    try:
        assert probe.spin_until(lambda: frames and len(states) > 5, 30.0), "the render node drew no frame"
        probe.spin(2.5)  # let the start-up changes settle
        before, keep_alives = len(frames), len(states)
        probe.spin(3.0)
        assert len(states) - keep_alives >= 2, "the liquid node sent no keep-alive to test against"
        assert len(frames) == before, f"{len(frames) - before} frames drawn of a still scene"

        cup = states[-1].containers[1]
        pose.publish(
            Pose(
                target=cup.name,
                position=np.asarray(cup.base) + [0.01, 0.0, 0.0],
                orientation=np.asarray(cup.orientation),
            )
        )
        assert probe.spin_until(lambda: len(frames) > before, 10.0), "a moved cup drew no frame"
        # The states were taken in, not refused by a comparison that raised (the renderer drew
        # the cup where it first was, for ever: a record's == asked its arrays for one truth value).
        probe.spin(1.5)  # a heartbeat carries the render node's counters
        render = {n["kind"]: n for n in client.query("nodes", graph)}["render"]
        errors = {s["topic"]: s["callback_errors"] for s in render["subscribes"] if s["callback_errors"]}
        assert not errors, f"render callbacks raised: {errors}"
    finally:
        probe.close()


def test_nothing_is_drawn_before_the_containers_levels_and_the_first_frame_shows_the_liquid(procs, graph, tmp_path):
    """A renderer started before the liquid node (or while it restarts) writes no frame of empty
    glass: its first frame already holds the tank's liquid."""
    from liquidlab.messages import Scene
    from liquidlab.nodes.world.scene import load_scene, scene_to_dict

    procs.node("render", mode="headless", width=160, height=120, out=str(tmp_path / "f_%04d.png"))
    probe = Node(name="probe")
    frames = []
    probe.subscribe(topics.FRAME, frames.append, policy="all")
    scene = probe.publisher(topics.SCENE)
    try:
        scene.publish(Scene(**scene_to_dict(load_scene("launch/scenes/lab.toml"))))
        probe.spin(3.0)
        assert not frames and not list(tmp_path.glob("f_*.png")), "frames drawn before any level came"
        procs.node("liquid")
        assert probe.spin_until(lambda: frames, 30.0), "no frame once the levels came"
        import imageio.v3 as iio

        first = iio.imread(tmp_path / "f_0000.png")[..., :3].astype(int)
        blue = (first[..., 2] > 200) & (first[..., 0] > 150) & (first[..., 0] < 230)  # the tank's liquid
        assert blue.sum() > 200, "the first frame shows no liquid"
    finally:
        probe.close()
