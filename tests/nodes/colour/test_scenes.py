"""SceneChoice (F5) without a node: which /scene the colour node uses, given scenes and the
container names of /liquid/containers at times the test chooses."""

from __future__ import annotations

from dataclasses import replace

import pytest

from liquidlab.nodes.colour.scenes import MAX_SCENES, SCENE_SWITCH_S, SceneChoice, SceneRefused, names_of
from liquidlab.nodes.world.scene import load_scene

from .test_node_scene import LAB, renamed

T0 = 100.0  # s: when the first scene is used (any monotonic time)


@pytest.fixture
def lab():
    return load_scene(LAB)


@pytest.fixture
def choice(lab):
    """A choice using the lab scene since T0, as the node leaves it after its first /scene."""
    c = SceneChoice()
    assert c.offer(lab) is True
    c.use(lab, T0)
    return c


def test_the_first_scene_is_used(lab):
    c = SceneChoice()
    assert c.offer(renamed(lab, "_b")) is True
    assert c.spec is None and c.key is None  # in use only once the caller uses it


def test_the_same_scene_again_changes_nothing(choice, lab):
    assert choice.offer(replace(lab)) is False  # equal, not the same object
    assert choice.spec is lab and list(choice.kept) == [names_of(lab)]


def test_another_scene_of_the_same_containers_is_used(choice, lab):
    assert choice.offer(replace(lab, path="lab2.toml")) is True


def test_a_scene_of_other_containers_is_refused_with_its_reason_and_kept_aside(choice, lab):
    other = renamed(lab, "_b")
    with pytest.raises(
        SceneRefused,
        match=r"/scene 'other.toml': refused: its containers "
        r"\['cup_b', 'tank_b'\] are not the \['cup', 'tank'\]",
    ):
        choice.offer(other)
    assert choice.spec is lab and choice.key == {"tank", "cup"}
    assert choice.kept[frozenset({"tank_b", "cup_b"})] is other


def test_the_switch_comes_only_after_scene_switch_s_of_its_containers_alone(choice, lab):
    other = renamed(lab, "_b")
    with pytest.raises(SceneRefused):
        choice.offer(other)
    names = names_of(other)
    assert choice.follow(names, T0 + 0.5 * SCENE_SWITCH_S) is None  # too soon
    assert choice.follow(names_of(lab), T0 + 0.6 * SCENE_SWITCH_S) is None  # the scene in use again
    assert choice.follow(names, T0 + 1.5 * SCENE_SWITCH_S) is None  # 0.9 since then: too soon
    spec, why = choice.follow(names, T0 + 1.6 * SCENE_SWITCH_S)
    assert spec is other and "switching to the /scene 'other.toml'" in why
    assert f"for {SCENE_SWITCH_S:.1f} s" in why
    assert choice.key == names_of(lab)  # until the caller uses it


def test_containers_of_no_kept_scene_never_switch(choice):
    assert choice.follow(frozenset({"jug"}), T0 + 100 * SCENE_SWITCH_S) is None


def test_at_most_max_scenes_are_kept_the_latest(choice, lab):
    others = [renamed(lab, f"_{k}") for k in range(MAX_SCENES + 1)]
    for other in others:
        with pytest.raises(SceneRefused):
            choice.offer(other)
    assert len(choice.kept) == MAX_SCENES
    assert list(choice.kept) == [names_of(s) for s in others[-MAX_SCENES:]]  # the lab's first out
    with pytest.raises(SceneRefused):
        choice.offer(others[1])  # offered again: now the latest
    assert list(choice.kept)[-1] == names_of(others[1])
    assert len(choice.kept) == MAX_SCENES


def test_states_of_containers_outside_the_scene_in_use_are_foreign(choice):
    assert choice.foreign(frozenset({"tank", "cup"})) is None
    assert choice.foreign(frozenset({"tank"})) is None
    reason = choice.foreign(frozenset({"tank", "jug"}))
    assert "containers ['jug'] are not in the /scene in use" in reason and "['cup', 'tank']" in reason
