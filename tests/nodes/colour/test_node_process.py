"""The colour node as a process, following the liquid node's ticks."""

from __future__ import annotations

import time

import numpy as np
import pytest

from liquidlab.messages import Pose, topics
from liquidlab.nodes.runtime import client
from liquidlab.nodes.runtime.errors import GraphError
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(120)

PER_M3 = 10.0 * 1e6  # particles_per_ml of lab.toml, per cubic metre


def test_colour_follows_the_liquid_and_the_filled_cup_turns_the_faucets_colour(procs, graph):
    procs.start("run", "liquid")
    procs.start("run", "colour")
    got = {"summary": [], "containers": [], "surface": []}
    probe = Node(name="probe")
    probe.subscribe(topics.SUMMARY, got["summary"].append, policy="latest")
    probe.subscribe(topics.CONTAINERS, got["containers"].append, policy="all")
    probe.subscribe(topics.SURFACE.of("tank"), got["surface"].append, policy="latest")
    pose = probe.publisher(topics.POSE)
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end and not (got["summary"] and got["surface"]):
            probe.spin_once(0.05)
        tank = {c.name: c for c in got["summary"][-1].containers}["tank"]
        assert tank.weight == pytest.approx(5e-3 * PER_M3, rel=1e-5)
        np.testing.assert_allclose(tank.average, [0.75, 0.85, 1.0, 1.0], atol=1e-4)
        surface = got["surface"][-1]
        assert surface.mask.sum() > 100 and surface.rgba.shape[-1] == 4
        # hold the cup under the faucet (x = 0.16, y = 0.55): it fills with red liquid
        end = time.monotonic() + 6
        while time.monotonic() < end:
            pose.publish(Pose(target="cup", position=np.array([0.16, 0.25, 0.0]), orientation=np.array([1.0, 0, 0, 0])))
            probe.spin(0.05)
        probe.spin(0.5)
        summary = got["summary"][-1]
        same_tick = [m for m in got["containers"] if m.tick == summary.tick]
        assert same_tick, "no container state of the summary's tick"
        cup_volume = {c.name: c for c in same_tick[0].containers}["cup"].volume
        cup = {c.name: c for c in summary.containers}["cup"]
        assert cup_volume > 1e-4  # more than 100 mL caught
        assert cup.weight == pytest.approx(cup_volume * PER_M3, rel=1e-6)  # colour follows the liquid
        np.testing.assert_allclose(cup.average, [0.9, 0.1, 0.1, 1.0], atol=0.02)
    finally:
        probe.close()


def test_volume_colour_goes_only_to_a_renderer_that_asks_and_holds_the_tank(procs, graph):
    """In a scene with ``sides = "volume"`` the colour node publishes /colour/volume/NAME once
    something subscribes (megabytes a message: none before), the tank's voxels cropped to its
    liquid, in the liquid's colour."""
    procs.start("run", "liquid", "--param", "scene=launch/scenes/volume.toml")
    procs.start("run", "colour")
    summaries, volumes = [], []
    probe = Node(name="probe")
    probe.subscribe(topics.SUMMARY, summaries.append, policy="latest")
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end and not summaries:
            probe.spin_once(0.05)
        probe.spin(1.5)
        (colour,) = [n for n in client.query("nodes") if n["name"] == "colour"]
        sent = sum(p["count"] for p in colour["publishes"] if p["topic"].startswith("/colour/volume/"))
        assert summaries and sent == 0, sent
        probe.subscribe(topics.VOLUME.of("tank"), volumes.append, policy="latest")
        end = time.monotonic() + 10
        while time.monotonic() < end and not volumes:
            probe.spin_once(0.05)
        message = volumes[-1]
        assert message.rgba.dtype == np.uint8 and message.rgba.shape[:3] == message.mask.shape
        assert message.spacing == pytest.approx(0.006) and message.mask.sum() > 1000
        # cropped to the liquid: the box's top layer holds some, the tank's 5 L fill 11 cm of 20
        assert message.mask[:, -1].any() and message.mask.shape[1] * message.spacing < 0.13
        np.testing.assert_allclose(message.rgba[message.mask].mean(axis=0) / 255, [0.75, 0.85, 1.0, 1.0], atol=2 / 255)
    finally:
        probe.close()


def test_side_colour_nobody_draws_waits_until_a_renderer_subscribes(procs, graph):
    """A container's side colour (its DCS buffer) diffuses only while something subscribes to
    its /colour/side/NAME, as the hub's registry tells the node: a lab drawn without side
    colour does not pay for it."""
    procs.start("run", "liquid")
    procs.start("run", "colour")
    probe = Node(name="probe")
    sides = []

    def unseen() -> list[str] | None:
        try:
            found = [n for n in client.query("nodes") if n["name"] == "colour"]
        except GraphError:  # the hub the nodes start is not up yet
            return None
        return found[0].get("work", {}).get("unseen_sides") if found else None

    try:
        end = time.monotonic() + 20
        while time.monotonic() < end and unseen() != ["cup", "tank"]:
            probe.spin(0.2)
        assert unseen() == ["cup", "tank"]
        probe.subscribe(topics.SIDE.of("tank"), sides.append, policy="latest")
        end = time.monotonic() + 10
        while time.monotonic() < end and unseen() != ["cup"]:
            probe.spin(0.2)
        assert unseen() == ["cup"]
    finally:
        probe.close()
