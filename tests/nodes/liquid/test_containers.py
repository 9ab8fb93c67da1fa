"""A container's pouring: excess over capacity leaves at F with the container's colour."""

import numpy as np
import pytest

from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt


def test_pouring_leaves_at_the_outflow_point_with_the_containers_colour(lab_with, quat, states):
    model = lab_with(cup_ml=400.0)
    model.set_pose("cup", [0.3, 0.3, 0.0], [1, 0, 0, 0])
    model.step()
    model.set_colour("cup", [0.2, 0.9, 0.1, 1.0])
    model.set_pose("cup", [0.3, 0.3, 0.0], quat(theta=60))
    model.step()
    cup = states(model)["cup"]
    assert cup.volume == pytest.approx(cup.max_volume, rel=1e-12)
    pos, col = model.particles()
    assert len(pos) == int(np.ceil((400e-6 - cup.max_volume) / 1e-7 - 1e-9))
    assert np.allclose(col, [0.2, 0.9, 0.1, 1.0])
    F = np.array(cup.outflow_point)
    assert np.linalg.norm(pos - F, axis=1).max() < 0.012  # just outside the rim, at F
    assert abs(model.ledger().imbalance) < 1e-15
    # Turn 5 deg more in one tick: the new particles (appended last) leave with the rim's
    # velocity plus 0.05 m/s outwards. The rim point is the lip just outside F.
    model.set_pose("cup", [0.3, 0.3, 0.0], quat(theta=65))
    vol_before = states(model)["cup"].volume
    model.step()
    cup = states(model)["cup"]
    new = slice(-int(np.ceil((vol_before - cup.volume) / 1e-7 - 1e-9)), None)
    cup_c = model._by_name["cup"]
    mouth = cup_c.cavity_b.faces[cup_c.cavity_b.mouth]
    k = int(np.flatnonzero(mouth == cup_c.outflow_index())[0])
    lip, F_b = cup_c.lips_b[k], cup_c.cavity_b.vertices[mouth[k]]
    R_prev, R_now = (rotation_from_tilt(0, np.radians(a), 0) for a in (60, 65))
    rim_velocity = (R_now @ lip - R_prev @ lip) / model.dt
    outward = R_now @ (lip - F_b) / np.linalg.norm(lip - F_b)
    vel = (model._particles.pos[new] - model._particles.prev[new]) / model.dt
    vel[:, 1] -= 0.5 * 9.81 * model.dt  # (P - P_prev) / dt lags v by g dt / 2 at the start
    assert np.allclose(vel, rim_velocity + 0.05 * outward, atol=1e-9)


def test_pour_start_points_lie_outside_the_outer_wall(shape_specs):
    for spec in shape_specs.values():
        c = Container(spec, 1 / 120)
        n, d = c.body.normals, c.body.d_outer
        slack = c.lips_b @ n.T - d
        assert (slack.max(1) > 0).all()  # outside the outer solid
        assert np.allclose(slack[:, c.body.mouth], 0.0)  # on the rim plane


def test_received_liquid_mixes_the_average_colour_by_volume(shape_specs):
    c = Container(shape_specs["frustum"], 1 / 120)
    c.volume, c.colour = 0.0, np.array([0.0, 0.0, 1.0, 1.0])
    c.receive(1e-6, [1.0, 0.0, 0.0, 1.0])  # an empty cup takes the colour it gets
    assert np.allclose(c.colour, [1, 0, 0, 1])
    c.receive(3e-6, [0.0, 1.0, 0.0, 1.0])
    assert np.allclose(c.colour, [0.25, 0.75, 0, 1]) and c.volume == pytest.approx(4e-6)


def test_bad_colours_are_rejected_with_the_field(lab_with):
    from liquidlab.nodes.liquid.model import InputError

    model = lab_with()
    for name, rgba, field in [
        ("mug", [0, 0, 0, 1], "/colour/summary.name"),
        ("cup", [0, 2, 0, 1], "/colour/summary.average"),
        ("cup", [0, np.nan, 0, 1], "/colour/summary.average"),
        ("cup", [0, 0, 1], "/colour/summary.average"),
    ]:
        with pytest.raises(InputError) as info:
            model.set_colour(name, rgba)
        assert info.value.field == field


@pytest.mark.parametrize("tilt", [(0, 0, 0), (10, 0, 0), (5, 12, 30)])
def test_the_closed_form_prism_level_matches_the_clipped_volume(shape_specs, tilt):
    from dataclasses import replace

    for shape in ("prism", "box"):
        spec = replace(shape_specs[shape], tilt_deg=tilt)
        c = Container(spec, 1 / 120)
        found = 0
        for frac in (0.3, 0.5, 0.7, 0.9):
            c.volume = frac * c.capacity()
            res = c._prism_level()
            if res is not None:  # (None where the surface reaches the bottom or the top)
                found += 1
                assert g.volume_below(c.cavity(), res.y) == pytest.approx(c.volume, rel=1e-12)
        assert found >= 2
        c.volume = 1e-9 * c.capacity()  # the surface would cut the bottom: no closed form
        assert tilt == (0, 0, 0) or c._prism_level() is None
