"""Fixtures shared by the tests of the nodes: the shipped scenes and their container shapes."""

from pathlib import Path

import pytest

from liquidlab.nodes.world.scene import load_scene
from liquidlab.tools.bench import oracle

SCENES = Path(__file__).resolve().parents[2] / "launch" / "scenes"


@pytest.fixture(scope="session")
def scene_file():
    """Function: the path of a shipped scene by stem (``lab``, ``prism``, ...)."""
    return lambda name: SCENES / f"{name}.toml"


@pytest.fixture(scope="session")
def shape_specs():
    """One ContainerSpec per shape: prism (the lab tank), frustum (the lab cup), box, hull."""
    lab = load_scene(SCENES / "lab.toml")
    return {
        "prism": lab.containers[0],
        "frustum": lab.containers[1],
        "box": load_scene(SCENES / "box.toml").containers[0],
        "hull": load_scene(SCENES / "hull.toml").containers[0],
    }


@pytest.fixture(scope="session")
def hull_volume_below():
    """`hull_volume_below(poly, y)`: volume of poly below Y = y by a convex hull (no clipping code)."""
    return oracle.hull_volume_below
