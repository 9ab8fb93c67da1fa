"""Swept collisions: particles never pass through a wall, moving or not."""

import numpy as np
import pytest

from liquidlab.launch.scene import ColourSpec, ContainerSpec, SceneSpec, WorldSpec
from liquidlab.nodes.liquid import geometry as g
from liquidlab.nodes.liquid.model import LiquidModel

CUP = ContainerSpec("cup", role="held", shape="frustum", sides=8, radius=0.035, top_radius=0.046,
                    height=0.105, thickness=0.003, base=(0.0, 0.1, 0.0), volume_ml=100.0)


def scene_with(containers, **world):
    return SceneSpec(WorldSpec(**world), ColourSpec(), tuple(containers), ())


def inside_cavity(points, poly):
    n, d = g.planes(poly)
    return ((points @ n.T - d) < -1e-9).all(1)


@pytest.mark.parametrize("tilt", [(0, 0, 0), (25, 0, 0), (0, -50, 30), (40, 35, 0)])
def test_particles_thrown_at_the_walls_never_get_inside(tilt):
    """Particles start below the mouth plane and move away from it, under gravity that also
    points away from it: they can only reach the cavity by passing through a wall."""
    R = g.rotation_from_tilt(*np.radians(tilt))
    spec = ContainerSpec("c", role="held", shape="prism", sides=8, radius=0.05, height=0.1,
                         thickness=0.003, base=(0, 0.3, 0), tilt_deg=tilt, volume_ml=0.0)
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
    assert m.containers()[0]["volume"] == 0.0
    assert abs(m.ledger()["imbalance"]) < 1e-15


def test_a_moving_wall_pushes_particles_instead_of_passing_them():
    m = LiquidModel(scene_with([CUP], floor_y=-1.0, gravity=0.0))
    # particles hanging in the air beside the cup, below its rim
    pts = np.column_stack([np.full(50, 0.08), np.linspace(0.11, 0.19, 50), np.zeros(50)])
    m.add_particles(pts, [0, 0, 0])
    cav0 = g.cavity(CUP)
    for k in range(1, 41):
        base = np.array([0.004 * k, 0.1, 0.0])     # 0.48 m/s towards them
        m.set_pose("cup", base, [1, 0, 0, 0])
        m.step()
        cav = g.transformed(cav0, np.eye(3), base)
        assert not inside_cavity(m._particles.pos, cav).any()
    assert len(m.particles()[0]) == 50
    assert (m._particles.pos[:, 0] > 0.16).all()       # pushed ahead of the wall


def test_drops_into_a_cup_standing_in_the_tank_land_in_the_cup(lab_with):
    """The cup stands 3 cm deep in the tank's liquid, empty: drops falling into its mouth
    cross the tank's level inside the cup, and must land in the cup, not in the tank."""
    model = lab_with()
    model.set_pose("cup", [0.0, 0.10, 0.0], [1, 0, 0, 0])
    model.step()
    assert model.containers()[1]["dipped_in"] == "tank"
    rng = np.random.default_rng(3)
    k = 200
    pts = np.column_stack([rng.uniform(-0.02, 0.02, k), np.full(k, 0.3), rng.uniform(-0.02, 0.02, k)])
    model.add_particles(pts, [0, 0, 0])
    into = {"cup": 0, "tank": 0}
    for _ in range(40):
        for e in model.step():
            into[e["container"]] += 1
    assert into == {"cup": k, "tank": 0}
