"""Fixtures for the liquid model tests: models of the lab scene, quaternions of tilts, a cup
path; a small cup and scenes made of given containers and faucets."""

import numpy as np
import pytest

from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt
from liquidlab.nodes.world.scene import ColourSpec, ContainerSpec, SceneSpec, WorldSpec, load_scene

CUP = ContainerSpec(
    "cup",
    role="held",
    shape="frustum",
    sides=8,
    radius=0.035,
    top_radius=0.046,
    height=0.105,
    thickness=0.003,
    base=(0.0, 0.1, 0.0),
    volume_ml=100.0,
)


def scene_with(containers=(), faucets=(), **world):
    """A scene of these containers and faucets, the world's defaults but for ``world``."""
    return SceneSpec(WorldSpec(**world), ColourSpec(), tuple(containers), tuple(faucets))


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
    return lambda phi=0.0, theta=0.0, psi=0.0: matrix_to_quat(rotation_from_tilt(*np.radians([phi, theta, psi])))


@pytest.fixture(scope="session")
def states():
    """Function: the model's containers by name."""
    return lambda model: {c.name: c for c in model.containers()}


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
            return [x, y, 0.0], matrix_to_quat(rotation_from_tilt(0.0, np.radians(th), 0.0))
    raise AssertionError(k)


@pytest.fixture(scope="session")
def cup_pose():
    """Function: the lab cup's (position [3], quaternion [w, x, y, z]) at a tick of its loop."""
    return _cup_pose
