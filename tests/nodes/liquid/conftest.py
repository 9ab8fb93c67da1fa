"""Shared fixtures for the liquid model tests: the shipped scenes and their container shapes."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from liquidlab.launch.scene import load_scene
from liquidlab.nodes.liquid import geometry as g

SCENES = Path(__file__).resolve().parents[3] / "launch" / "scenes"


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


@pytest.fixture
def lab_with(scene_file):
    """Function: a LiquidModel of the lab scene without the tap, the cup holding ``cup_ml``."""
    from dataclasses import replace

    from liquidlab.nodes.liquid.model import LiquidModel

    def make(cup_ml: float = 0.0) -> "LiquidModel":
        lab = load_scene(scene_file("lab"))
        tank, cup = lab.containers
        return LiquidModel(replace(lab, faucets=(), containers=(tank, replace(cup, volume_ml=cup_ml))))

    return make


@pytest.fixture(scope="session")
def quat():
    """Function: the quaternion [w, x, y, z] of the seed's tilt (phi, theta, psi) in degrees."""
    import numpy as np

    from liquidlab.nodes.liquid import geometry as g

    return lambda phi=0.0, theta=0.0, psi=0.0: g.matrix_to_quat(g.rotation_from_tilt(*np.radians([phi, theta, psi])))


@pytest.fixture(scope="session")
def states():
    """Function: the model's containers by name."""
    return lambda model: {c["name"]: c for c in model.containers()}


def _hull_volume_below(poly, y: float) -> float:
    """Independent oracle (m^3): the convex hull of the vertices below y and the edge crossings."""
    V = poly.vertices
    pts = [V[V[:, 1] <= y]]
    for i, j in poly.edges:
        a, b = V[i], V[j]
        if (a[1] - y) * (b[1] - y) < 0:
            pts.append((a + (y - a[1]) / (b[1] - a[1]) * (b - a))[None])
    return ConvexHull(np.concatenate(pts)).volume


@pytest.fixture(scope="session")
def hull_volume_below():
    """`hull_volume_below(poly, y)`: volume of poly below Y = y by a convex hull (no clipping code)."""
    return _hull_volume_below


# A 10 s loop for the lab cup: fill under the tap, pour into the tank, dip and scoop, lift out,
# spill onto the floor beside the tank, come back. (tick in the loop, (x, y, theta_deg))
CUP_KEYS = [
    (0, (0.16, 0.30, 0)),
    (300, (0.16, 0.30, 0)),
    (420, (0.0, 0.30, 0)),
    (540, (0.0, 0.30, 110)),
    (620, (0.0, 0.30, 0)),
    (720, (0.0, 0.02, 0)),
    (760, (0.0, 0.02, 0)),
    (860, (0.0, 0.32, 0)),
    (960, (0.35, 0.32, 0)),
    (1040, (0.35, 0.32, 130)),
    (1120, (0.35, 0.32, 0)),
    (1200, (0.16, 0.30, 0)),
]


def _cup_pose(tick):
    k = tick % 1200
    for (t0, a), (t1, b) in zip(CUP_KEYS, CUP_KEYS[1:]):
        if t0 <= k <= t1:
            s = (k - t0) / (t1 - t0)
            x, y, th = np.array(a) * (1 - s) + np.array(b) * s
            return [x, y, 0.0], g.matrix_to_quat(g.rotation_from_tilt(0.0, np.radians(th), 0.0))
    raise AssertionError(k)


@pytest.fixture(scope="session")
def cup_pose():
    """Function: the lab cup's (position [3], quaternion [w, x, y, z]) at a tick of its loop."""
    return _cup_pose
