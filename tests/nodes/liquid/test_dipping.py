"""Dipping and scooping: displacement by the outer solid, inflow over the rim, lift-out."""

import numpy as np
import pytest

from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import quat_to_matrix


def test_scooping_takes_the_cups_capacity_at_its_tilt_from_the_tank(lab_with, quat, states):
    model = lab_with()
    q = quat(theta=12)
    tank0 = states(model)["tank"].volume
    path = list(np.arange(0.30, 0.015, -0.0025)) + list(np.arange(0.015, 0.32, 0.0025))
    for y in path:
        model.set_pose("cup", [0.0, y, 0.0], q)
        model.step()
        assert abs(model.ledger().imbalance) <= 1e-9 * tank0
    cup, tank = states(model)["cup"], states(model)["tank"]
    assert cup.dipped_in is None
    assert cup.volume == pytest.approx(cup.max_volume, rel=1e-12)
    cap = g.capacity(g.transformed(g.cavity(model.scene.containers[1]), quat_to_matrix(q), cup.base))
    assert cup.volume == pytest.approx(cap, rel=1e-12)
    assert tank0 - tank.volume == pytest.approx(cup.volume, abs=1e-15)


def test_a_dipped_cup_displaces_the_tank_liquid_by_its_outer_solid(lab_with, states, hull_volume_below):
    model = lab_with()
    base = [0.0, 0.06, 0.0]  # rim at 0.165: above the raised level, so no inflow yet
    model.set_pose("cup", base, [1, 0, 0, 0])
    model.step()
    cup, tank = states(model)["cup"], states(model)["tank"]
    assert cup.dipped_in == "tank" and cup.volume == 0.0
    y = tank.level_y
    spec_t, spec_c = model.scene.containers
    tank_cav = g.transformed(g.cavity(spec_t), np.eye(3), spec_t.base)
    cup_out = g.transformed(g.outer(spec_c), np.eye(3), base)
    liquid = hull_volume_below(tank_cav, y) - hull_volume_below(cup_out, y)
    assert liquid == pytest.approx(5000e-6, rel=1e-9)
    assert cup.displaced_volume == pytest.approx(hull_volume_below(cup_out, y), rel=1e-9)
    assert y > 0.12676 + 0.001
