"""Any number of guests in one host (DESIGN 3.6, seed eq. 2.9), against a convex-hull oracle.

The oracle (``tools/bench/oracle.py``) solves the host's level by Brent's method on volumes of
convex hulls of vertices and edge crossings (no clipping code of the model), with every guest's
outer solid inside the tank's cavity, so that U_k(y) is the outer solid's own volume below y.
"""

from dataclasses import replace

import numpy as np
import pytest

from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import quat_to_matrix
from liquidlab.nodes.world.scene import ContainerSpec, load_scene
from liquidlab.tools.bench.oracle import host_level

TUBE = ContainerSpec(
    "tube",
    shape="frustum",
    sides=8,
    radius=0.02,
    top_radius=0.022,
    height=0.16,
    thickness=0.002,
)
# Three places in the lab tank (octagon, circumradius 0.12 m, floor at y = 0.008): a held tube
# (tilted about z, its top swinging toward -x) and two fixed ones, none touching another.
PLACES = [("held", (0.0, 0.03, 0.06)), ("fixed", (0.06, 0.02, -0.02)), ("fixed", (-0.06, 0.02, 0.0))]


def _guests(n: int) -> list[ContainerSpec]:
    return [replace(TUBE, name=f"tube{k}", role=role, base=base) for k, (role, base) in enumerate(PLACES[:n])]


def _model(lab, guests, tank_ml: float, guest_ml: float = 0.0) -> LiquidModel:
    tank = replace(lab.containers[0], volume_ml=tank_ml)
    return LiquidModel(replace(lab, faucets=(), containers=(tank, *(replace(s, volume_ml=guest_ml) for s in guests))))


def _world(spec: ContainerSpec, solid, q=(1.0, 0.0, 0.0, 0.0), base=None):
    return g.transformed(
        solid(spec), quat_to_matrix(np.asarray(q, float)), np.asarray(spec.base if base is None else base)
    )


@pytest.mark.parametrize("n", [0, 1, 2, 3])
@pytest.mark.parametrize("tilt_deg", [0.0, 15.0])
@pytest.mark.parametrize("tank_ml", [3000.0, 5000.0])
def test_each_guest_displaces_by_its_outer_solid(scene_file, hull_volume_below, quat, n, tilt_deg, tank_ml):
    lab = load_scene(scene_file("lab"))
    guests = _guests(n)
    model = _model(lab, guests, tank_ml, guest_ml=20.0)
    q = quat(theta=tilt_deg)
    if n:
        model.set_pose("tube0", PLACES[0][1], q)
    model.step()
    states = {c.name: c for c in model.containers()}
    poses = [q] + [(1.0, 0.0, 0.0, 0.0)] * 2
    outers = [_world(s, g.outer, p) for s, p in zip(guests, poses)]
    tank = _world(lab.containers[0], g.cavity)
    y = host_level(tank_ml * 1e-6, tank, outers)
    assert states["tank"].level_y == pytest.approx(y, rel=1e-9)
    for s, outer in zip(guests, outers):
        assert states[s.name].dipped_in == "tank"
        assert states[s.name].displaced_volume == pytest.approx(hull_volume_below(outer, y), rel=1e-9)
        assert states[s.name].volume == pytest.approx(20e-6, rel=1e-12)  # rims above the level
    assert model.ledger().imbalance == pytest.approx(0.0, abs=1e-18)


def test_a_submerged_tilted_guest_cavity_above_its_outflow_point_is_host_liquid(scene_file, hull_volume_below, quat):
    """Tilted 30° with its low lip under the level and its high lip above, the tube fills over
    the low lip; the tank's liquid then also fills the tube's cavity between that lip and the
    level (the term that makes the host's level right once a guest is under)."""
    lab = load_scene(scene_file("lab"))
    short = replace(TUBE, name="tube0", role="held", height=0.11, base=(0.0, 0.03, 0.03))
    model = _model(lab, [short], 5000.0)
    q = quat(theta=30.0)
    model.set_pose("tube0", short.base, q)
    model.step()
    states = {c.name: c for c in model.containers()}
    cavity = _world(short, g.cavity, q)
    k = len(cavity.vertices) // 2  # bottom ring, then the rim
    f_y = cavity.vertices[k:, 1].min()
    cap = hull_volume_below(cavity, f_y)
    tube, tank = states["tube0"], states["tank"]
    assert tube.outflow_point[1] == pytest.approx(f_y, abs=1e-12)
    assert tube.volume == pytest.approx(cap, rel=1e-9)
    assert tank.volume == pytest.approx(5000e-6 - tube.volume, abs=1e-18)
    host = _world(lab.containers[0], g.cavity)
    outer = _world(short, g.outer, q)
    y = host_level(tank.volume, host, [outer], [(cavity, f_y)])
    assert y - f_y > 0.01 and cavity.vertices[k:, 1].max() > y  # the low lip well under, the high one out
    assert tank.level_y == pytest.approx(y, rel=1e-9)
    assert tube.displaced_volume == pytest.approx(
        hull_volume_below(outer, y) - (hull_volume_below(cavity, y) - cap), rel=1e-9
    )


def test_guests_filling_in_turn_share_the_host_level_at_each_lip(scene_file, hull_volume_below):
    """Two empty fixed cups with lips at different heights in a tank being filled: the tank's
    liquid runs into the lower one first, then the higher one, and none is created or lost."""
    lab = load_scene(scene_file("lab"))
    low = replace(TUBE, name="low", height=0.06, base=(0.06, 0.02, 0.0))
    high = replace(TUBE, name="high", height=0.10, base=(-0.06, 0.02, 0.0))
    model = _model(lab, [low, high], 1500.0)
    total = 1500e-6
    seen = []
    for _ in range(220):
        model.add_particles([[0.0, 0.3, 0.07]] * 5, [0, 0, 0], volume=4e-6)
        total += 20e-6
        model.step()
        s = {c.name: c for c in model.containers()}
        seen.append((s["tank"].level_y, s["low"].volume, s["high"].volume))
        assert abs(model.ledger().imbalance) <= 1e-9 * total
    levels, lows, highs = map(np.array, zip(*seen))
    low_lip, high_lip = 0.02 + 0.06, 0.02 + 0.10
    # the high cup gets nothing until the low one is full; neither while the level is below its lip
    assert (highs[lows < lows.max() * (1 - 1e-9)] == 0).all()
    assert (lows[levels < low_lip - 1e-9] == 0).all() and (highs[levels < high_lip - 1e-9] == 0).all()
    assert lows.max() > 0 and highs.max() > 0
    cap_low = hull_volume_below(_world(low, g.cavity), low_lip)
    assert lows[-1] == pytest.approx(cap_low, rel=1e-9)


def test_two_guests_close_but_apart_each_count_once(scene_file, hull_volume_below):
    """Outer solids 1 mm apart at their rims: both displace, fully, and the sum is the oracle's."""
    lab = load_scene(scene_file("lab"))
    r_out = TUBE.top_radius + TUBE.thickness
    half_gap = r_out + 0.0005
    pair = [replace(TUBE, name=n, base=(x, 0.02, 0.0)) for n, x in (("a", half_gap), ("b", -half_gap))]
    outers = [_world(s, g.outer) for s in pair]
    gap = outers[0].vertices[:, 0].min() - outers[1].vertices[:, 0].max()
    assert 0 < gap < 0.0015
    model = _model(lab, pair, 5000.0)
    model.step()
    states = {c.name: c for c in model.containers()}
    y = host_level(5000e-6, _world(lab.containers[0], g.cavity), outers)
    assert states["tank"].level_y == pytest.approx(y, rel=1e-9)
    assert states["a"].dipped_in == states["b"].dipped_in == "tank"


def test_a_held_container_pours_into_another_held_one(quat):
    """Two held cups (DESIGN 3.6: any number are held): one, turned over in a second, pours over
    its lip; the other, held under that lip, catches the stream."""
    from .conftest import CUP, scene_with

    pourer = replace(CUP, name="pourer", base=(0.0, 0.4, 0.0), volume_ml=200.0)
    catcher = replace(CUP, name="catcher", base=(0.3, 0.1, 0.0), volume_ml=0.0)
    model = LiquidModel(scene_with([pourer, catcher]))
    model.step()
    for tick in range(360):
        if tick <= 120:  # 0 to 110 deg in a second; the catcher's base kept 12 cm under the lip
            model.set_pose("pourer", pourer.base, quat(theta=110 * tick / 120))
            lip = {c.name: c for c in model.containers()}["pourer"].outflow_point
            model.set_pose("catcher", lip - [0.0, 0.12, 0.0], [1.0, 0.0, 0.0, 0.0])
        model.step()
    states = {c.name: c for c in model.containers()}
    assert states["pourer"].volume < 1e-6 and states["catcher"].volume > 150e-6  # most of the stream
    ledger = model.ledger()
    assert abs(ledger.imbalance) <= 1e-12
    assert states["catcher"].volume + ledger.in_flight + ledger.removed == pytest.approx(200e-6, rel=1e-12)
