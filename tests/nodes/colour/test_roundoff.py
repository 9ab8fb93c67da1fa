"""Float32 round-off does not pile up: what a field holds stays the sum of what came in and left.

The oracle is the float64 running sum of the weights deposited and removed. A float32 cell of a
few thousand holds its value to about 2e-4; a stream lands the same drop in it thousands of times,
and without the carried round-off each landing rounded the same way (5e-2 of drift a second of
stream, found by the hour-long stress run as colour left in an emptied cup).
"""

import numpy as np
import pytest

from liquidlab.nodes.colour.field import ColourField

from .test_field import RED, disk

DROP = 0.99998713       # N V of one 1e-7 m^3 drop (not a float32 number)


def cup(weight: float) -> ColourField:
    f = ColourField((30, 30), 3, dtype=np.float32)
    f.fill(disk(), weight, RED)
    return f


ROUNDING = float(np.spacing(np.float32(8192)))   # one rounding of the fullest cell here


def test_a_stream_into_one_cell_keeps_the_sum_of_its_drops():
    f, exact = cup(500.0), 500.0
    for tick in range(3000):
        f.deposit_many(np.full((18, 2), 15), np.full(18, DROP), np.tile(RED, (18, 1)))
        exact += 18 * DROP
    assert f.u[0].max() > 4096          # the cell under the stream: float32 spacing 4.9e-4
    assert f.totals()[0] == pytest.approx(exact, abs=4 * ROUNDING)


@pytest.mark.parametrize("near", [None, (15, 15)], ids=["at the average", "near the stream"])
def test_liquid_passing_through_a_cup_leaves_what_it_held(near):
    f, held = cup(2936.43), 2936.43
    for frame in range(200):
        f.deposit_many(np.full((5156, 2), 15), np.full(5156, DROP), np.tile(RED, (5156, 1)))
        taken, _ = f.remove(5156 * DROP, near=near)
        assert taken == pytest.approx(5156 * DROP, rel=1e-12)
    assert f.totals()[0] == pytest.approx(held, abs=4 * ROUNDING)

