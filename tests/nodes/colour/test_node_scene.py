"""The colour node and /scene (F5): a scene naming other containers than the one in use is
refused with its reason and kept aside; the node switches to it only when the liquid node
reports those containers. The node runs in this process, its callbacks called directly."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import pytest

from liquidlab.messages import ContainerStates, Scene
from liquidlab.nodes.colour import scenes
from liquidlab.nodes.colour.node import ColourNode
from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.world.scene import load_scene, scene_to_dict

LAB = Path(__file__).resolve().parents[3] / "launch" / "scenes" / "lab.toml"


def renamed(scene, suffix: str):
    """The scene with every container renamed (the same shapes under other names)."""
    return replace(scene, containers=[replace(c, name=c.name + suffix) for c in scene.containers], path="other.toml")


def states(scene, tick: int) -> ContainerStates:
    """/liquid/containers of a liquid node running ``scene``, after ``tick`` steps."""
    liquid = LiquidModel(scene)
    for _ in range(tick):
        liquid.step()
    return ContainerStates(containers=liquid.containers(), tick=tick)


@pytest.fixture
def node(graph):
    n = ColourNode(name="scene_colour", graph_name=graph, auto_hub=False)
    yield n
    n.close()


def test_a_scene_of_other_containers_is_refused_with_its_reason_and_the_model_kept(node, caplog):
    lab = load_scene(LAB)
    node.on_scene(Scene(**scene_to_dict(lab)))
    model = node.model
    node.on_containers(states(lab, 1))
    with caplog.at_level(logging.WARNING):
        node.on_scene(Scene(world={}, colour={}, containers=[], path="impostor"))
    assert node.model is model
    assert node.counters["rejected_scenes"] == 1
    assert "/scene 'impostor': refused" in caplog.text and "['cup', 'tank']" in caplog.text
    node.on_containers(states(lab, 2))  # the colour node goes on
    assert node.stepper.tick == 2 and "rejected_states" not in node.counters


def test_the_node_switches_to_a_kept_scene_once_the_liquid_reports_its_containers(node, monkeypatch):
    lab = load_scene(LAB)
    other = renamed(lab, "_b")
    first, second = states(other, 1), states(other, 2)  # made before the clock matters
    node.on_scene(Scene(**scene_to_dict(lab)))
    node.on_scene(Scene(**scene_to_dict(other)))  # the liquid node restarted with another scene
    node.on_containers(first)  # too soon: refused, the old scene kept
    assert node.scenes.key == {"tank", "cup"} and node.counters["rejected_states"] == 1
    monkeypatch.setattr(scenes, "SCENE_SWITCH_S", 0.0)
    node.on_containers(second)
    assert node.scenes.key == {"tank_b", "cup_b"} and node.stepper.tick == 2
    assert [s.name for s in node.model.summary()] == ["tank_b", "cup_b"]


def test_one_stray_state_does_not_switch_while_the_liquid_reports_the_scene_in_use(node, monkeypatch):
    lab = load_scene(LAB)
    liquid = [states(lab, tick) for tick in range(1, 4)]
    stray = states(renamed(lab, "_b"), 4)
    node.on_scene(Scene(**scene_to_dict(lab)))
    node.on_scene(Scene(**scene_to_dict(renamed(lab, "_b"))))
    monkeypatch.setattr(scenes, "SCENE_SWITCH_S", 0.5)
    for msg in liquid:
        node.on_containers(msg)
    node.on_containers(stray)  # a stray message among the liquid's
    assert node.scenes.key == {"tank", "cup"} and node.stepper.tick == 3
