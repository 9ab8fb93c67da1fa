"""The ledger's imbalance is the contract's formula."""

import pytest

from liquidlab.nodes.liquid.ledger import VolumeLedger as Ledger


def test_imbalance_is_initial_plus_poured_minus_the_rest():
    led = Ledger(initial=5.0, poured=2.0, in_containers=4.0, in_flight=1.5, removed=1.0)
    assert led.imbalance == pytest.approx(0.5)
    record = led.record(tick=3)
    assert (record.initial, record.poured, record.in_containers, record.in_flight, record.removed) == (
        5.0,
        2.0,
        4.0,
        1.5,
        1.0,
    )
    assert record.imbalance == led.imbalance and record.tick == 3
    assert Ledger(initial=1.0, in_containers=1.0).imbalance == 0.0
