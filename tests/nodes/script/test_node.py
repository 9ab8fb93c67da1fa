"""The script node as a process: the poses it publishes against hand-computed interpolation."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from liquidlab.messages import topics
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(60)

SCRIPT = """
target = "beaker"
interpolation = "linear"
[[keyframe]]
time = 0.0
position = [0.0, 0.3, 0.0]
[[keyframe]]
time = 2.0
position = [0.2, 0.3, -0.1]
tilt_deg = [0.0, 90.0, 0.0]
"""


def start_script(procs, **params):
    """The node in its own process: `liquidlab run script --param ...`."""
    return procs.node("script", **params)


def receive(n, timeout=20.0):
    """The first `n` poses heard on /input/pose (policy all)."""
    probe, got = Node(name="probe"), []
    try:
        probe.subscribe(topics.POSE, got.append, policy="all")
        end = time.monotonic() + timeout
        while len(got) < n and time.monotonic() < end:
            probe.spin_once(0.05)
    finally:
        probe.close()
    assert len(got) >= n, f"only {len(got)} poses in {timeout} s"
    return got


def test_published_poses_follow_the_keyframes(procs, tmp_path):
    path = tmp_path / "path.toml"
    path.write_text(SCRIPT)
    start_script(procs, path=str(path), rate="50")
    time.sleep(2.0)  # the script waits for a subscriber before its time starts
    poses = receive(40)
    assert poses[0].position[0] < 0.08
    # Each pose is stamped with the graph time it was computed for: x = 0.1 m/s * t gives the
    # script's start from any pose on the ramp; every other pose must then match exactly.
    first = next(p for p in poses if 0.0 < p.position[0] < 0.2)
    start_ns = first.header.stamp - first.position[0] / 0.1 * 1e9
    for p in poses:
        t = min(max((p.header.stamp - start_ns) * 1e-9, 0.0), 2.0)
        assert p.target == "beaker"
        np.testing.assert_allclose(p.position, [0.1 * t, 0.3, -0.05 * t], atol=1e-6)
        half = math.radians(45.0 * t) / 2
        np.testing.assert_allclose(p.orientation, [math.cos(half), 0, 0, math.sin(half)], atol=1e-5)
    stamps = [p.header.stamp for p in poses]
    assert stamps == sorted(stamps) and 0.01 < np.median(np.diff(stamps)) * 1e-9 < 0.04


def test_loop_starts_again_and_target_param_overrides(procs, tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SCRIPT.replace("time = 2.0", "time = 0.4"))
    start_script(procs, path=str(path), rate="50", loop="true", target="cup")
    poses = receive(50)
    xs = [p.position[0] for p in poses]
    assert {p.target for p in poses} == {"cup"}
    wraps = sum(1 for a, b in zip(xs, xs[1:]) if b < a - 0.05)  # each loop jumps back to x = 0
    assert wraps >= 1 and max(xs) > 0.15


def test_a_bad_script_stops_the_node_naming_the_file_and_field(procs, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[[keyframe]]\ntime = 1.0\nposition = [0, 0, 0]\n[[keyframe]]\ntime = 0.5\nposition = [0, 0, 0]\n")
    proc = start_script(procs, path=str(path))
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert f"{path}: keyframe[1].time: 0.5 s does not come after 1.0" in out


def test_the_default_is_the_demo(procs):
    start_script(procs)
    poses = receive(3)
    assert poses[0].target == "cup"
    np.testing.assert_allclose(poses[0].position[1], 0.30, atol=1e-9)  # the scene's cup height


def test_a_script_of_two_targets_publishes_each_its_own_path(procs, tmp_path):
    path = tmp_path / "two.toml"
    tube = '[[keyframe]]\ntime = 0.0\nposition = [0.5, 0.2, 0.0]\ntarget = "tube"\n'
    path.write_text(SCRIPT + tube + tube.replace("time = 0.0", "time = 4.0").replace("0.5, 0.2", "0.5, 0.6"))
    start_script(procs, path=str(path), rate="50")
    time.sleep(2.0)
    poses = receive(60)
    assert {p.target for p in poses} == {"beaker", "tube"}
    beaker = [p for p in poses if p.target == "beaker"]
    first = next(p for p in beaker if 0.0 < p.position[0] < 0.2)
    start_ns = first.header.stamp - first.position[0] / 0.1 * 1e9
    for p in poses:
        t = max((p.header.stamp - start_ns) * 1e-9, 0.0)
        expected = [0.1 * min(t, 2.0), 0.3, -0.05 * min(t, 2.0)] if p.target == "beaker" else [0.5, 0.2 + 0.1 * t, 0.0]
        np.testing.assert_allclose(p.position, expected, atol=1e-6)
    stamps = {p.target: sorted(q.header.stamp for q in poses if q.target == p.target) for p in poses}
    assert set(stamps["beaker"]) & set(stamps["tube"]), "both poses of a tick carry its stamp"


def test_a_target_param_for_a_script_of_two_targets_is_refused(procs, tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(SCRIPT + '[[keyframe]]\ntime = 0.0\nposition = [0.5, 0.2, 0.0]\ntarget = "tube"\n')
    proc = start_script(procs, path=str(path), target="cup")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert "target: the script moves several containers (beaker, tube)" in out


def test_with_a_scene_that_names_a_demo_it_plays_that_demo(procs, scene_file):
    start_script(procs, scene=str(scene_file("bench")))
    poses = receive(6)
    assert {p.target for p in poses} == {"beaker", "tube"}
    np.testing.assert_allclose(next(p for p in poses if p.target == "tube").position, [0.24, 0.22, 0.12], atol=1e-9)
