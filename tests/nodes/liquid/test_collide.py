"""Swept collisions: particles never pass through a wall, moving or not."""

import numpy as np
import pytest

from liquidlab.nodes.liquid.collide import NONE, BodyPose, _distances, _events, _quiet, hits, stack
from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt
from liquidlab.nodes.world.scene import ContainerSpec, load_scene

from .conftest import CUP, scene_with


def inside_cavity(points, poly):
    n, d = g.planes(poly)
    return ((points @ n.T - d) < -1e-9).all(1)


@pytest.mark.parametrize("tilt", [(0, 0, 0), (25, 0, 0), (0, -50, 30), (40, 35, 0)])
def test_particles_thrown_at_the_walls_never_get_inside(tilt):
    """Particles start below the mouth plane and move away from it, under gravity that also
    points away from it: they can only reach the cavity by passing through a wall."""
    R = rotation_from_tilt(*np.radians(tilt))
    spec = ContainerSpec(
        "c",
        role="held",
        shape="prism",
        sides=8,
        radius=0.05,
        height=0.1,
        thickness=0.003,
        base=(0, 0.3, 0),
        tilt_deg=tilt,
        volume_ml=0.0,
    )
    m = LiquidModel(scene_with([spec], floor_y=-1.0))
    cav = g.transformed(g.cavity(spec), R, spec.base)
    n_m, d_m = (x[cav.mouth] for x in g.planes(cav))
    rng = np.random.default_rng(7)
    centre = cav.vertices.mean(0)
    k = 12000
    dirs = rng.normal(size=(k, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    start = centre + dirs * rng.uniform(0.09, 0.2, (k, 1))
    vel = (centre - start) * rng.uniform(3, 12, (k, 1)) + rng.normal(0, 0.3, (k, 3))
    ok = (start @ n_m < d_m - 0.01) & (vel @ n_m <= 0)
    start, vel = start[ok], vel[ok]
    m.add_particles(start, vel)
    ticks = 40
    for _ in range(ticks):
        assert m.step() == []
        assert len(m._particles) == len(start)
        assert not inside_cavity(m._particles.pos, cav).any()
    t = ticks * m.dt
    ballistic = start + vel * t + 0.5 * np.array([0, -9.81, 0]) * t * t
    bounced = np.linalg.norm(m._particles.pos - ballistic, axis=1) > 1e-3
    assert len(start) > 1500 and bounced.mean() > 0.3
    assert m.containers()[0].volume == 0.0
    assert abs(m.ledger().imbalance) < 1e-15


def test_a_moving_wall_pushes_particles_instead_of_passing_them():
    m = LiquidModel(scene_with([CUP], floor_y=-1.0, gravity=0.0))
    # particles hanging in the air beside the cup, below its rim
    pts = np.column_stack([np.full(50, 0.08), np.linspace(0.11, 0.19, 50), np.zeros(50)])
    m.add_particles(pts, [0, 0, 0])
    cav0 = g.cavity(CUP)
    for k in range(1, 41):
        base = np.array([0.004 * k, 0.1, 0.0])  # 0.48 m/s towards them
        m.set_pose("cup", base, [1, 0, 0, 0])
        m.step()
        cav = g.transformed(cav0, np.eye(3), base)
        assert not inside_cavity(m._particles.pos, cav).any()
    assert len(m.particles()[0]) == 50
    assert (m._particles.pos[:, 0] > 0.16).all()  # pushed ahead of the wall


def test_drops_into_a_cup_standing_in_the_tank_land_in_the_cup(lab_with):
    """The cup stands 3 cm deep in the tank's liquid, empty: drops falling into its mouth
    cross the tank's level inside the cup, and must land in the cup, not in the tank."""
    model = lab_with()
    model.set_pose("cup", [0.0, 0.10, 0.0], [1, 0, 0, 0])
    model.step()
    assert model.containers()[1].dipped_in == "tank"
    rng = np.random.default_rng(3)
    k = 200
    pts = np.column_stack([rng.uniform(-0.02, 0.02, k), np.full(k, 0.3), rng.uniform(-0.02, 0.02, k)])
    model.add_particles(pts, [0, 0, 0])
    into = {"cup": 0, "tank": 0}
    for _ in range(40):
        for e in model.step():
            into[e.container] += 1
    assert into == {"cup": k, "tank": 0}


def _poses_around(rng, containers, nested):
    """Random poses of the lab's two bodies, moving or not, the cup nested in the tank or not."""
    poses = []
    for c in containers:
        R0 = rotation_from_tilt(*rng.normal(0, 0.5, 3))
        t0 = rng.normal(0, 0.05, 3)
        still = rng.random() < 0.4
        R1 = R0 if still else rotation_from_tilt(*rng.normal(0, 0.5, 3))
        t1 = t0 if still else t0 + rng.normal(0, 0.01, 3)
        level = t1[1] + rng.uniform(-0.02, 0.15)
        poses.append(BodyPose(R1, t1, R0, t0, level, t1 + R1 @ c.centre_b))
    if nested:
        t = poses[0].t + [0, 0.05, 0]
        cup = poses[1]
        poses[1] = BodyPose(cup.R, t, cup.R_prev, t, cup.level_y, cup.axis_point)
    return poses


def test_the_pre_test_sets_aside_only_segments_without_events(scene_file):
    """hits() skips the segments its cheap test calls quiet; the full event computation over
    every segment (the oracle) must give exactly the same answer, and the quiet ones none."""
    lab = load_scene(scene_file("lab"))
    containers = [Container(c, 1 / 120) for c in lab.containers]
    planes = stack([c.body for c in containers])
    rng = np.random.default_rng(11)
    seen = np.zeros(3, int)
    skipped = 0
    for trial in range(40):
        poses = _poses_around(rng, containers, nested=trial % 3 == 0)
        p0 = rng.normal(0, 0.1, (3000, 3)) + poses[trial % 2].t
        p1 = p0 + rng.normal(0, 0.02, (3000, 3)) * rng.choice([0.0, 1.0, 5.0], (3000, 1))
        got = hits(planes, poses, p0, p1)
        level = np.array([q.level_y for q in poses])[:, None]
        c0 = _distances(
            p0,
            planes["n"],
            planes["d_cavity"],
            np.stack([q.R_prev for q in poses]),
            np.stack([q.t_prev for q in poses]),
        )
        c1 = _distances(
            p1, planes["n"], planes["d_cavity"], np.stack([q.R for q in poses]), np.stack([q.t for q in poses])
        )
        t, kind, body, face = _events(planes, level, c0, c1, p0[:, 1], p1[:, 1])
        assert np.array_equal(got.t, t) and np.array_equal(got.kind, kind)
        assert np.array_equal(got.body, body) and np.array_equal(got.face, face)
        quiet = _quiet(c0, c1, p0[:, 1], p1[:, 1], level, planes["thick"]).all(0)
        assert (kind[quiet] == NONE).all()
        seen += np.bincount(kind, minlength=3)
        skipped += quiet.sum()
    # every case was exercised, and most segments were set aside
    assert (seen > 1000).all() and skipped > 0.5 * 40 * 3000
