"""Float32 round-off does not pile up: what a field holds stays the sum of what came in and left.

The oracle is the float64 running sum, per quantity (P and the four Q), of what was put into a
field and what it reported taken. A float32 cell of a few thousand holds its value to about
2e-4; a stream lands the same drop in it thousands of times, and each landing used to round
the same way (5e-2 of drift a second of stream, found by the hour-long stress runs as colour
left in an emptied cup).
"""

import numpy as np
import pytest

from liquidlab.nodes.colour.field import ColourField

from .test_field import BLUE, RED, disk

DROP = 0.99998713  # N V of one 1e-7 m^3 drop (not a float32 number)
ROUNDING = float(np.spacing(np.float32(8192)))  # one rounding of the fullest cell here


class Books:
    """A float32 field and the float64 sums (5,) of what went in and what it reported taken."""

    def __init__(self, weight: float, colour=RED):
        self.field = ColourField((30, 30), 3, dtype=np.float32)
        self.field.fill(disk(), weight, colour)
        self.sums = weight * np.append(1.0, colour)

    def deposit(self, cells, weights, colours) -> None:
        self.field.deposit_many(np.asarray(cells), weights, colours)
        self.sums += np.append(weights.sum(), weights @ colours)

    def remove(self, weight: float, near=None) -> tuple[float, np.ndarray]:
        taken, pigment = self.field.remove(weight, near=near)
        self.sums -= np.append(taken, pigment)
        return taken, pigment

    def drift(self) -> float:
        """The largest difference, over P and the Q, between what is stored and the books."""
        weight, pigment = self.field.totals()
        return float(np.abs(np.append(weight, pigment) - self.sums).max())


def drops(n: int, colour=BLUE) -> tuple[np.ndarray, np.ndarray]:
    return np.full(n, DROP), np.tile(colour, (n, 1))


def test_a_stream_into_one_cell_keeps_the_sum_of_its_drops():
    books = Books(500.0)
    for _ in range(3000):
        books.deposit(np.full((18, 2), 15), *drops(18))
    assert books.field.u[0].max() > 4096  # the cell under the stream: float32 spacing 4.9e-4
    assert books.sums[0] == pytest.approx(500.0 + 54000 * DROP, rel=1e-12)
    assert books.drift() <= 4 * ROUNDING


def test_drops_spread_over_cells_keep_their_sums():
    books, rng = Books(500.0), np.random.default_rng(5)
    for _ in range(3000):
        cells = rng.integers(12, 18, size=(18, 2))  # repeats and single landings
        books.deposit(cells, *drops(18))
    assert books.drift() <= 4 * ROUNDING


@pytest.mark.parametrize("near", [None, (15, 15)], ids=["at the average", "near the stream"])
def test_liquid_passing_through_a_cup_leaves_what_it_held(near):
    books = Books(2936.43)
    for _ in range(200):
        books.deposit(np.full((5156, 2), 15), *drops(5156))
        average = books.sums[1:] / books.sums[0]
        taken, pigment = books.remove(5156 * DROP, near=near)
        assert taken == 5156 * DROP
        if near is None:  # the books' average colour, not noise
            assert np.allclose(pigment / taken, average, rtol=1e-6)
    assert books.drift() <= 4 * ROUNDING
    assert books.field.totals()[0] == pytest.approx(2936.43, abs=4 * ROUNDING)


@pytest.mark.parametrize("near", [None, (15, 15)], ids=["at the average", "near a point"])
def test_removals_too_small_to_change_a_float32_cell_still_leave(near):
    books = Books(2936.43)
    for _ in range(2000):
        taken, pigment = books.remove(1e-5, near=near)
        # at the colour there, not black (float32 holds a cell's colour to about 1e-5 here)
        assert taken == 1e-5 and np.allclose(pigment / taken, RED, rtol=1e-4)
        books.deposit([[15, 15]], np.array([1e-5]), np.array([RED]))  # the trace is stored later
    assert books.drift() <= 4 * ROUNDING


def test_emptying_never_hands_out_a_negative_quantity():
    rng = np.random.default_rng(3)
    cell = np.zeros((4, 4), bool)
    cell[1, 1] = True
    for trial in range(2000):
        f = ColourField((4, 4), 1, dtype=np.float32)
        weight = rng.uniform(0.5, 2.0)
        f.fill(cell, weight, [rng.uniform(0, 1), 0.5, 0.5, 1.0])
        if weight - 1e-9 < f.totals()[0]:
            f.remove(weight - 1e-9)  # all the books hold but a trace
        taken, pigment = f.remove(np.inf)
        assert taken >= 0 and (pigment >= 0).all(), (trial, taken, pigment)
        assert not f.u.any()
