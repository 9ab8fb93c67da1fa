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
from liquidlab.messages.fields import INLINE_BYTES, DecodeError

DEMO = Path(__file__).parents[2] / "recordings" / "demo.mcap"
# an older demo, recorded when every array went in a frame of its own
FRAMES_ONLY = Path(__file__).parent / "data" / "frames-only.mcap"
ODD_VALUES = [
    None,
    True,
    False,
    0,
    -1,
    3,
    2**64 - 1,
    -(2**63),
    0.5,
    -0.0,
    1e300,
    float("nan"),
    float("inf"),
    -float("inf"),
    "",
    "cup",
    b"\x00",
    [],
    [1.0, 0.0, 0.0],
    [1.0, 0.0, 0.0, 0.0],
    [True, 0, 0],
    [0.5, float("nan"), 0.0],
    {},
    {"__nd__": 0, "dtype": "<f4", "shape": [0, 3]},
    {"__nd__": 7, "dtype": "<f4", "shape": [1, 3]},
    {"__nd__": 0, "dtype": "<f8", "shape": [1, 3]},
    {"dtype": "<f4", "shape": [0, 3], "data": b""},
    {"dtype": "<f4", "shape": [1, 3], "data": bytes(12)},
    {"dtype": "<f4", "shape": [1, 3], "data": bytes(8)},
    {"dtype": "<f4", "shape": [1, 3], "data": "x"},
    {"__nd__": 0, "dtype": "<f4", "shape": [1, 3], "data": bytes(12)},
]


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
        assert (math.isnan(got) and math.isnan(want)) or (
            got == want and math.copysign(1, got) == math.copysign(1, want)
        ), path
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


@pytest.mark.parametrize("recording", [DEMO, FRAMES_ONLY], ids=["demo", "frames-only"])
def test_every_message_of_the_demo_recording_decodes_as_the_reference(recording):
    from liquidlab.tools.recording.reader import Recording

    taken = 0
    with Recording(recording) as rec:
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


@pytest.mark.parametrize("side", [4, 40])  # rgba in the payload, rgba in its own frame
def test_array_values_outside_bounds_or_not_finite_go_to_the_reference(side):
    from liquidlab.messages import SurfaceColour

    rgba = np.zeros((side, side, 4), np.float32)
    msg = SurfaceColour(origin=np.zeros(3), spacing=0.003, rgba=rgba, mask=np.ones((side, side), bool))
    payload, arrays = encoded(msg)
    tree = msgpack.unpackb(payload)
    assert ("data" in tree["rgba"]) == (rgba.nbytes <= INLINE_BYTES)
    for bad in (np.nan, np.inf, -0.5, 1.5):
        values = rgba.copy()
        values[2, 1, 3] = bad
        if "data" in tree["rgba"]:
            assert not check_agreement(
                SurfaceColour, msgpack.packb(_replaced(tree, ("rgba", "data"), values.tobytes())), arrays
            )
        else:
            index = tree["rgba"]["__nd__"]
            swapped = [values.tobytes() if i == index else a for i, a in enumerate(arrays)]
            assert not check_agreement(SurfaceColour, payload, swapped)


@pytest.mark.parametrize("recording", [DEMO, FRAMES_ONLY], ids=["demo", "frames-only"])
def test_encoding_writes_the_bytes_msgpack_writes(recording):
    from liquidlab.tools.recording.reader import Recording

    with Recording(recording) as rec:
        for i, recorded in enumerate(rec.messages()):
            if i % 5:
                continue
            envelope, msg = codec.decode(recorded.frames)
            frames = codec.encode(envelope.topic, msg, envelope.publisher, envelope.seq, envelope.t_pub, envelope.flags)
            assert frames[1] == msgpack.packb(
                [msg.TYPE, msg.VERSION, envelope.publisher, envelope.seq, envelope.t_pub, envelope.flags]
            )
            assert frames[2] == msgpack.packb(
                msg.to_wire([])
            )  # (not the recorded bytes: decoding normalises quaternions)


ENVELOPE_VALUES = [None, True, 0, -5, 2**64 - 1, 1.0, "", "Pose", b"Pose", [], {}]


def test_envelopes_parse_as_a_plain_msgpack_oracle_says():
    good = ["Pose", 1, "talker:2:b", 7, 1_700_000_000_000_000_000, 0]
    cases = [good, good[:5], [*good, 0], {"type": "Pose"}, "Pose"]
    cases += [[*good[:i], v, *good[i + 1 :]] for i in range(len(good)) for v in ENVELOPE_VALUES]
    accepted = 0
    for fields in cases:
        raw = msgpack.packb(fields)
        oracle = msgpack.unpackb(raw)
        ok = type(oracle) is list and [type(v) for v in oracle] == [str, int, str, int, int, int]
        try:
            envelope = codec.parse_envelope([b"/input/pose\0", raw, b"\x80"])
        except DecodeError as exc:
            assert not ok and exc.path == "envelope", fields
        else:
            assert ok and tuple(envelope) == ("/input/pose", *oracle), fields
            accepted += 1
    assert accepted == 1 + 4 * 3 + 2 * 2  # the good one; 3 other ints in 4 int places; 2 other strings in 2
    with pytest.raises(DecodeError, match="frame 0 is not UTF-8"):
        codec.parse_envelope([b"\xff\xfe\0", msgpack.packb(good), b"\x80"])


def _records_of_every_type():
    from liquidlab.tools.recording.reader import Recording

    records = [cls.from_plain(cls.example()) for cls in REGISTRY.values()]
    with Recording(DEMO) as rec:
        seen: dict[str, int] = {}
        for recorded in rec.messages():
            if seen.setdefault(recorded.type, 0) < 20:
                seen[recorded.type] += 1
                records.append(codec.decode(recorded.frames)[1])
    return records


def test_the_generated_encoder_writes_what_the_specs_write():
    for record in _records_of_every_type():
        generated, by_specs = [], []
        wire = record.to_wire(generated)
        assert "to_wire" in type(record).__dict__  # installed on first use
        assert_same(wire, record.wire_by_specs(by_specs))
        assert [a.tobytes() for a in generated] == [a.tobytes() for a in by_specs]
        # nested records are encoded by their generated encoders: the round trip holds them
        frames = codec.encode("/t", record, "p", 1, 0)
        assert_same(codec.decode([bytes(memoryview(f)) for f in frames])[1], record)


@pytest.mark.parametrize("rows", [4, 400])  # in the payload, in frames
def test_the_generated_encoder_converts_arrays_as_the_specs_do(rows):
    """An array of another dtype, or not C-ordered, goes out as the field's dtype, contiguous."""
    from liquidlab.messages import Particles

    positions = np.arange(rows * 3, dtype=np.float64).reshape(3, rows).T  # (rows, 3), Fortran-ordered float64
    msg = Particles(positions=positions, colours=np.ones((rows, 4), np.float32)[:, ::-1])
    generated, by_specs = [], []
    wire = msg.to_wire(generated)
    assert wire == msg.wire_by_specs(by_specs)
    sent = [memoryview(a) for a in generated] or [wire[name]["data"] for name in ("positions", "colours")]
    assert len(sent) == 2 and len(generated) == (0 if rows * 16 <= INLINE_BYTES else 2)
    assert [np.asarray(a).dtype for a in sent] == [np.float32, np.float32]
    assert all(a.c_contiguous for a in sent)
    assert [a.tobytes() for a in generated] == [a.tobytes() for a in by_specs]
    assert np.array_equal(codec.decode(codec.encode("/t", msg, "p", 1, 0))[1].positions, positions)


def test_a_subclass_of_an_encoded_record_encodes_its_own_fields():
    from dataclasses import dataclass

    from liquidlab.messages import Pose

    @dataclass(kw_only=True)
    class TaggedPose(Pose):
        tag: str = "x"

    pose = Pose(target="cup", position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0]))
    assert "tag" not in pose.to_wire([])  # Pose's generated encoder is installed
    tagged = TaggedPose(target="cup", position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0]), tag="t")
    assert tagged.to_wire([]) == tagged.wire_by_specs([]) and tagged.to_wire([])["tag"] == "t"
    assert "tag" not in pose.to_wire([])
