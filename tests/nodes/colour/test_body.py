"""The side faces placement hands the model: the liquid body's, as the previous clip made it.

``clip_below`` itself is held bit for bit to the previous loop clip in
``tests/nodes/liquid/test_clip_patterns.py``; here placement's use of it is checked against
that oracle: the same faces and normals, and None where the body has fewer than two faces or
the container is empty.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from liquidlab.nodes.colour.placement import ContainerGeometry
from liquidlab.nodes.colour.side import face_normals, liquid_side_faces
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.scene import load_scene

TESTS = Path(__file__).resolve().parents[2]
SCENES = TESTS.parent / "launch" / "scenes"


def _oracle_module():
    spec = importlib.util.spec_from_file_location(
        "clip_patterns_oracle", TESTS / "nodes" / "liquid" / "test_clip_patterns.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ORACLE = _oracle_module()


def cavities():
    specs = [c for f in sorted(SCENES.glob("*.toml")) for c in load_scene(f).containers]
    return [geo.cavity(s) for s in specs]


def oracle(world, level):
    """What placement did before: the side faces of the loop clip (None: fewer than 2 faces)."""
    body = ORACLE.clip_halfspace_loop(world, (0.0, 1.0, 0.0), level)
    return None if len(body.faces) < 2 else liquid_side_faces(body)[0]


@pytest.mark.parametrize("seed", range(3))
def test_placement_side_faces_match_the_previous_clip(seed):
    rng = np.random.default_rng(seed)
    for cavity in cavities():
        for _ in range(3):
            world = ORACLE.posed(cavity, rng, upright=seed == 0)
            for level in ORACLE.levels(world.vertices[:, 1], rng)[::2]:
                faces, normals = ContainerGeometry._side_faces(world, float(level), 1e-6)
                want = oracle(world, float(level))
                if want is None:
                    assert faces is None and normals is None
                    continue
                assert len(faces) == len(want) and all(map(np.array_equal, faces, want))
                assert np.array_equal(normals, face_normals(want))


def test_an_empty_container_has_no_side_faces():
    world = geo.transformed(cavities()[0], np.eye(3), np.zeros(3))
    level = float(world.vertices[:, 1].min()) + 0.01
    assert ContainerGeometry._side_faces(world, level, 0.0) == (None, None)
    assert ContainerGeometry._side_faces(world, level, float("nan")) == (None, None)
