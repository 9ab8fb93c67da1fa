"""The render node's "same data again?" test, which spares a still scene its redraws."""

from __future__ import annotations

import numpy as np
from msgspec.structs import replace

from liquidlab.messages import ContainerState
from liquidlab.nodes.render.node import _same


def state(**changes) -> ContainerState:
    fields = dict(
        name="cup",
        base=np.zeros(3),
        centre=np.array([0.0, 0.05, 0.0]),
        orientation=np.array([1.0, 0.0, 0.0, 0.0]),
        tilt=np.zeros(3),
        volume=1e-4,
        level=0.05,
        level_y=0.05,
        max_volume=3e-4,
        outflow_point=np.array([0.0, 0.1, 0.04]),
    )
    return ContainerState(**(fields | changes))


def test_records_holding_arrays_compare_by_value():
    given = ([state(), state(name="tank")],)
    assert _same(given, ([state(), state(name="tank")],))  # new objects, same values
    assert not _same(given, ([state(base=np.array([0.01, 0.0, 0.0])), state(name="tank")],))
    assert not _same(given, ([replace(state(), volume=2e-4), state(name="tank")],))
    assert not _same(given, ([state()],))
    assert not _same(None, given)


def test_arrays_differ_by_shape_and_dtype_too():
    assert _same((np.zeros(3), "a"), (np.zeros(3), "a"))
    assert not _same((np.zeros(3),), (np.zeros(4),))
    assert not _same((np.zeros(3),), (np.zeros(3, np.float32),))
    assert not _same((np.zeros(3),), ([0.0, 0.0, 0.0],))
