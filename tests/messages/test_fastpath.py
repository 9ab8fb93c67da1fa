"""The msgspec fast path against the reference decoder (the specs in Python), its oracle.

Whatever the fast path accepts, the reference accepts with an equal record; whatever the
reference refuses, the fast path refuses too, and codec.decode then gives the reference's reason.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgpack
import numpy as np
import pytest

from liquidlab.messages import REGISTRY, codec, fastpath
from liquidlab.messages.base import Struct
from liquidlab.messages.fields import DecodeError

DEMO = Path(__file__).parents[2] / "recordings" / "demo.mcap"
ODD_VALUES = [None, True, False, 0, -1, 3, 2**64 - 1, -2**63, 0.5, -0.0, 1e300, float("nan"), float("inf"),
              -float("inf"), "", "cup", b"\x00", [], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [True, 0, 0],
              [0.5, float("nan"), 0.0], {}, {"__nd__": 0, "dtype": "<f4", "shape": [0, 3]},
              {"__nd__": 7, "dtype": "<f4", "shape": [1, 3]}, {"__nd__": 0, "dtype": "<f8", "shape": [1, 3]}]


def assert_same(got, want, path="$"):
    """Equal values of equal types: records field by field, arrays with dtype and shape, -0.0 apart."""
    assert type(got) is type(want), f"{path}: {type(got).__name__} != {type(want).__name__}"
    if isinstance(want, Struct):
        assert list(got.__dict__) == list(want.__dict__), path
        for name in want.__dict__:
            assert_same(got.__dict__[name], want.__dict__[name], f"{path}.{name}")
    elif isinstance(want, np.ndarray):
        assert got.dtype == want.dtype and got.shape == want.shape, path
        assert got.tobytes() == want.tobytes(), path
    elif isinstance(want, (list, tuple)):
        assert len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same(g, w, f"{path}[{i}]")
    elif isinstance(want, dict):
        assert list(got) == list(want), path
        for k in want:
            assert_same(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, float):
        assert (math.isnan(got) and math.isnan(want)) or (got == want and math.copysign(1, got) == math.copysign(1, want)), path
    else:
        assert got == want, path


def reference(cls, payload: bytes, arrays: list):
    """The reference decoder's record, or its DecodeError."""
    try:
        return cls.from_wire(msgpack.unpackb(payload), arrays)
    except DecodeError as exc:
        return exc


def check_agreement(cls, payload: bytes, arrays: list) -> bool:
    """The fast path against the reference on one payload; whether the fast path accepted it."""
    want = reference(cls, payload, arrays)
    fast = fastpath.decoder(cls)
    assert fast is not None, f"{cls.TYPE} has no fast path"
    try:
        got = fast(payload, arrays)
    except fastpath.REFUSED:
        got = None
    if got is not None:
        assert not isinstance(want, DecodeError), f"{cls.TYPE}: fast path accepted what the reference refuses: {want}"
        assert_same(got, want)
    envelope = codec.Envelope("/t", cls.TYPE, cls.VERSION, "p", 1, 0, 0)
    try:
        combined = codec.decode_payload(envelope, [b"/t\0", b"", payload, *arrays])
    except DecodeError as exc:
        assert isinstance(want, DecodeError) and str(exc) == str(want)
    else:
        assert not isinstance(want, DecodeError)
        assert_same(combined, want)
    return got is not None


def encoded(msg) -> tuple[bytes, list]:
    frames = codec.encode("/t", msg, "p", 1, 0)
    return bytes(frames[2]), [memoryview(f).tobytes() for f in frames[3:]]


@pytest.mark.parametrize("type_name", sorted(REGISTRY))
def test_every_type_has_a_fast_path_that_decodes_its_example_as_the_reference(type_name):
    cls = REGISTRY[type_name]
    payload, arrays = encoded(cls.from_plain(cls.example()))
    assert check_agreement(cls, payload, arrays)


def test_every_message_of_the_demo_recording_decodes_as_the_reference():
    from liquidlab.tools.recording.reader import Recording

    taken = 0
    with Recording(DEMO) as rec:
        for i, msg in enumerate(rec.messages()):
            if i % 7 and msg.type not in ("Scene", "View"):  # a sample of the frequent types
                continue
            taken += check_agreement(REGISTRY[msg.type], bytes(msg.frames[2]), [bytes(f) for f in msg.frames[3:]])
    assert taken > 1000


def _paths(value, path=()):
    """Every place in a payload tree: map keys and list items, depth first."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield (*path, k)
            yield from _paths(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield (*path, i)
            yield from _paths(v, (*path, i))


def _replaced(tree, path, value):
    """A deep copy of tree with the value at path replaced (or removed when value is _GONE)."""
    tree = msgpack.unpackb(msgpack.packb(tree))
    node = tree
    for key in path[:-1]:
        node = node[key]
    if value is _GONE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return tree


_GONE = object()


@pytest.mark.parametrize("type_name", sorted(REGISTRY))
def test_mutated_payloads_are_refused_by_the_fast_path_wherever_the_reference_refuses(type_name):
    cls = REGISTRY[type_name]
    payload, arrays = encoded(cls.from_plain(cls.example()))
    tree = msgpack.unpackb(payload)
    refused = 0
    for path in _paths(tree):
        for value in [*ODD_VALUES, _GONE]:
            mutated = msgpack.packb(_replaced(tree, path, value))
            refused += not check_agreement(cls, mutated, arrays)
    extra = msgpack.packb({**tree, "unknown": 1})
    check_agreement(cls, extra, arrays)
    assert refused > 0 or not tree


def test_array_values_outside_bounds_or_not_finite_go_to_the_reference():
    from liquidlab.messages import SurfaceColour

    rgba = np.zeros((4, 4, 4), np.float32)
    msg = SurfaceColour(origin=np.zeros(3), spacing=0.003, rgba=rgba, mask=np.ones((4, 4), bool))
    payload, arrays = encoded(msg)
    for bad in (np.nan, np.inf, -0.5, 1.5):
        values = rgba.copy()
        values[2, 1, 3] = bad
        index = next(i for i, a in enumerate(arrays) if len(a) == values.nbytes)
        swapped = [values.tobytes() if i == index else a for i, a in enumerate(arrays)]
        assert not check_agreement(SurfaceColour, payload, swapped)
