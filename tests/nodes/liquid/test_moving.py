"""A held container moving every tick: the per-pose shortcuts against the plain computation.

Each shortcut (a level carried along a move without a turn, a capacity kept per rotation, dip
values kept per pair of poses, a section's raster kept while only a hole moves, the section
and the raster themselves) is checked against what it replaces, computed from scratch, or
against an independent oracle (convex hulls, the halfspace clip).
"""

import numpy as np
import pytest

from liquidlab.nodes.liquid import ripples as rp
from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.liquid.level import level_for_volume
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt

SHAPES = ["prism", "frustum", "box", "hull"]


def _moved(c: Container, t, R) -> None:
    c.set_pose(np.asarray(t, dtype=np.float64), R)
    c.begin_tick()


@pytest.mark.parametrize("shape", SHAPES)
def test_a_move_without_a_turn_carries_the_level_and_the_capacity(shape, shape_specs, hull_volume_below):
    spec = shape_specs[shape]
    c = Container(spec, 1 / 120)
    R = rotation_from_tilt(*np.radians([15.0, 25.0, 5.0]))
    _moved(c, [0.0, 0.3, 0.0], R)
    c.volume = 0.45 * c.capacity()
    c.update_level()
    rng = np.random.default_rng(4)
    for _ in range(30):
        _moved(c, c.t + rng.uniform(-0.01, 0.01, 3), R)
        c.update_level()
        assert c.last_steps == 0  # carried, not solved
        fresh = level_for_volume(c.cavity(), c.volume)  # the plain computation, cold
        assert c.level_y == pytest.approx(fresh.y, abs=1e-9)
        assert abs(hull_volume_below(c.cavity(), c.level_y) - c.volume) <= 2e-9 * c.volume
        assert c.capacity() == pytest.approx(g.capacity(c.cavity()), rel=1e-12)


def test_a_turn_solves_again_and_clears_the_capacity(shape_specs):
    c = Container(shape_specs["frustum"], 1 / 120)
    c.volume = 2e-4
    for deg in (0.0, 10.0, 20.0, 35.0):
        R = rotation_from_tilt(0.0, np.radians(deg), 0.0)
        _moved(c, [0.1, 0.3, 0.0], R)
        c.update_level()
        assert c.capacity() == pytest.approx(g.capacity(c.cavity()), rel=1e-12)
        fresh = level_for_volume(c.cavity(), c.volume)
        assert c.level_y == pytest.approx(fresh.y, abs=1e-9)


def test_the_dipped_level_matches_a_solve_from_scratch_while_moving_and_held(lab_with, states, hull_volume_below):
    model = lab_with()
    spec_t, spec_c = model.scene.containers
    tank_cav = g.transformed(g.cavity(spec_t), np.eye(3), spec_t.base)
    # down into the liquid (displacing it), held there while the tank flows in, then lifted
    # (its outer bottom stays above the tank's floor, so its outer solid is all in the cavity)
    down = [0.12 - 0.004 * k for k in range(28)]
    path = down + [0.012] * 40 + down[::-1]
    dipped = 0
    for y in path:
        model.set_pose("cup", [0.0, y, 0.0], [1, 0, 0, 0])
        model.step()
        cup, tank = states(model)["cup"], states(model)["tank"]
        if cup.dipped_in is None:
            continue
        cup_out = g.transformed(g.outer(spec_c), np.eye(3), cup.base)
        cup_cav = g.transformed(g.cavity(spec_c), np.eye(3), cup.base)
        level = tank.level_y
        # the tank's liquid by hulls: its cavity below the level, less the cup's outer solid,
        # plus the cup's cavity above its rim once submerged (DESIGN 3.6)
        liquid = hull_volume_below(tank_cav, level) - hull_volume_below(cup_out, level)
        if level > cup.outflow_point[1] + 1e-12:
            liquid += hull_volume_below(cup_cav, level) - cup.max_volume
        assert liquid == pytest.approx(tank.volume, rel=1e-8)
        dipped += 1
    assert dipped > 60
    assert abs(model.ledger().imbalance) <= 1e-15


@pytest.mark.parametrize("shape", SHAPES)
def test_the_section_is_the_cap_of_the_halfspace_clip(shape, shape_specs):
    rng = np.random.default_rng(5)
    for body in (g.cavity(shape_specs[shape]), g.outer(shape_specs[shape])):
        for _ in range(40):
            R = rotation_from_tilt(*rng.uniform(-1.5, 1.5, 3))
            poly = g.transformed(body, R, rng.uniform(-0.2, 0.2, 3))
            ys = poly.vertices[:, 1]
            y = rng.uniform(ys.min(), ys.max())
            ring = g.section(poly, y)
            cut = g.clip_below(poly, y)
            cap = cut.vertices[cut.faces[cut.cap]]
            assert len(ring) == len(cap)
            gap = np.linalg.norm(ring[:, None, :] - cap[None, :, :], axis=2)
            assert gap.min(1).max() <= 1e-12 and gap.min(0).max() <= 1e-12
            x, z = ring[:, 0], ring[:, 2]
            assert np.dot(z, np.roll(x, -1)) - np.dot(x, np.roll(z, -1)) > 0  # ccw from above


def _inside_everywhere(polygon, x, z):
    """The raster without the bounding-box shortcut: every cell tested against every edge."""
    inside = np.full(np.broadcast(x, z).shape, len(polygon) >= 3)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        inside &= (b[2] - a[2]) * (x - a[0]) - (b[0] - a[0]) * (z - a[2]) >= 0
    return inside


def test_the_raster_tests_only_the_bounding_box_and_loses_no_cell(shape_specs):
    rng = np.random.default_rng(6)
    c = (np.arange(70) + 0.5) * 0.003
    for shape in SHAPES:
        body = g.outer(shape_specs[shape])
        for _ in range(25):
            poly = g.transformed(body, rotation_from_tilt(*rng.uniform(-1, 1, 3)), rng.uniform(-0.05, 0.05, 3))
            ring = g.section(poly, poly.vertices[:, 1].mean())
            x, z = rng.uniform(-0.2, 0.0) + c[None, :], rng.uniform(-0.2, 0.0) + c[:, None]
            assert np.array_equal(rp._inside(ring, x, z), _inside_everywhere(ring, x, z))


def test_a_moving_hole_keeps_the_sections_raster_and_gives_the_fresh_mask(shape_specs):
    tank, cup = shape_specs["prism"], shape_specs["frustum"]
    centre, radius = g.enclosing_sphere(tank)
    cav = g.cavity(tank)
    kept = rp.Ripples(0.003, radius, 1 / 120)
    for k in range(12):
        hole = g.section(g.transformed(g.outer(cup), np.eye(3), [0.004 * k - 0.02, 0.0, 0.01]), 0.1)
        fresh = rp.Ripples(0.003, radius, 1 / 120)  # nothing kept: the whole raster
        for r in (kept, fresh):
            r.set_surface(centre, 0.1, k, lambda: g.section(cav, 0.1), lambda hole=hole: [hole])
        assert np.array_equal(kept.mask, fresh.mask)
        assert 0 < kept.mask.sum() < _inside_everywhere(g.section(cav, 0.1), *_grid(fresh)).sum()


def _grid(r):
    c = (np.arange(r.n) + 0.5) * r.d
    return r.origin[0] + c[None, :], r.origin[2] + c[:, None]


def test_near_duplicate_section_points_are_dropped_as_np_unique_does():
    rng = np.random.default_rng(7)
    tol = 1e-14
    for _ in range(50):
        pts = rng.uniform(-0.1, 0.1, (rng.integers(3, 12), 3))
        pts = np.concatenate([pts, pts[rng.integers(0, len(pts), 4)]])  # exact repeats
        rng.shuffle(pts)
        _, first = np.unique(np.round(pts / (16 * tol)), axis=0, return_index=True)
        assert np.array_equal(g._unique_rows(pts, tol), pts[np.sort(first)])


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("tilt", [(0, 0, 0), (10, 0, 0), (20, 30, 15), (0, 70, 0)])
def test_a_containers_volume_below_matches_the_clipped_volume(shape, tilt, shape_specs):
    c = Container(shape_specs[shape], 1 / 120)
    _moved(c, [0.05, 0.2, -0.03], rotation_from_tilt(*np.radians(tilt)))
    lo, hi = c.bounds_y()
    for y in np.linspace(lo - 0.01, hi + 0.01, 41):
        v, a = c.volume_area_below(y)
        v0, a0 = g.volume_area_below(c.cavity(), y)  # the clip, the plain computation
        assert v == pytest.approx(v0, rel=1e-12, abs=1e-18)
        assert a == pytest.approx(a0, rel=1e-12, abs=1e-16)
