"""The ledger's imbalance is the contract's formula."""

import pytest

from liquidlab.nodes.liquid.ledger import Ledger


def test_imbalance_is_initial_plus_poured_minus_the_rest():
    led = Ledger(initial=5.0, poured=2.0, in_containers=4.0, in_flight=1.5, removed=1.0)
    assert led.imbalance == pytest.approx(0.5)
    d = led.as_dict()
    assert set(d) == {"initial", "poured", "in_containers", "in_flight", "removed", "imbalance"}
    assert d["imbalance"] == led.imbalance
    assert Ledger(initial=1.0, in_containers=1.0).imbalance == 0.0
