"""SideFaces (the side faces by clip pattern) against the liquid's clip, bit for bit."""

from pathlib import Path

import numpy as np
import pytest

from liquidlab.launch.scene import load_scene
from liquidlab.nodes.colour.body import SideFaces
from liquidlab.nodes.colour.side import liquid_side_faces
from liquidlab.nodes.liquid import geometry as geo

SCENES = Path(__file__).resolve().parents[3] / "launch" / "scenes"


def cavities():
    specs = [c for f in sorted(SCENES.glob("*.toml")) for c in load_scene(f).containers]
    return [geo.cavity(s) for s in specs]


def oracle(world, level):
    """What placement did before: clip, then the body's side faces (None: fewer than 2 faces)."""
    body = geo.clip_below(world, level)
    return None if len(body.faces) < 2 else liquid_side_faces(body)[0]


def same(got, want):
    if want is None or got is None:
        return got is None and want is None
    return len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want))


def levels(world, rng):
    """Levels through the body, at and a rounding beside every vertex, below and above it."""
    y = world.vertices[:, 1]
    lo, hi = y.min(), y.max()
    return np.concatenate([rng.uniform(lo, hi, 30), y, np.nextafter(y, np.inf),
                           y + 1e-13 * (hi - lo), y - 1e-13 * (hi - lo), [lo - 0.01, hi + 0.01]])


@pytest.mark.parametrize("seed", range(6))
def test_side_faces_match_the_clip_bit_for_bit_at_any_pose_and_level(seed):
    rng = np.random.default_rng(seed)
    for cavity in cavities():
        faces = SideFaces()
        for _ in range(4):
            tilt = 0.0 if seed == 0 else rng.uniform(-1.2, 1.2, 3)
            R = geo.rotation_from_tilt(*np.broadcast_to(tilt, 3))
            world = geo.transformed(cavity, R, rng.uniform(-0.3, 0.3, 3))
            for level in levels(world, rng):           # many levels share a pattern: reused
                assert same(faces(world, float(level)), oracle(world, float(level))), level


def test_a_filling_cup_reuses_its_pattern():
    cavity = cavities()[-1]
    world = geo.transformed(cavity, np.eye(3), np.zeros(3))
    faces = SideFaces()
    lo = world.vertices[:, 1].min()
    for level in lo + np.linspace(0.001, 0.02, 40):
        assert same(faces(world, float(level)), oracle(world, float(level)))
    assert len(faces._recipes) == 1                       # one clip's bookkeeping for 40 ticks
