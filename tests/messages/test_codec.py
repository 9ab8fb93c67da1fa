"""The wire codec: every type round-trips, bad input is rejected with a reason, garbage never crashes."""

from __future__ import annotations

import functools
from typing import Annotated

import msgpack
import msgspec
import numpy as np
import pytest

from liquidlab.messages import REGISTRY, codec, lookup, topics
from liquidlab.messages.base import Message, Struct, array_hook, decoded
from liquidlab.messages.fields import INLINE_BYTES, Array, DecodeError, Vec
from liquidlab.messages.input import Pose
from liquidlab.messages.liquid import Particles


def frames_of(msg: Message, topic: str = "/t") -> list[bytes]:
    """What a subscriber receives: every frame as bytes (as recv_multipart gives them)."""
    return [bytes(memoryview(f)) for f in codec.encode(topic, msg, "pub:1:x", 7, 123)]


def pose(**over):
    fields = dict(target="cup", position=np.array([0.1, 0.2, 0.3]), orientation=np.array([1.0, 0, 0, 0]))
    return Pose(**(fields | over))


@pytest.mark.parametrize("type_name", sorted(REGISTRY))
def test_every_type_round_trips_its_example(type_name):
    cls = lookup(type_name)
    msg = cls.from_plain(cls.example())
    envelope, back = codec.decode(frames_of(msg))
    assert envelope.type == type_name and envelope.seq == 7 and envelope.t_pub == 123
    assert back.to_plain() == msg.to_plain()


def test_small_arrays_travel_in_the_payload_and_keep_dtype_and_shape():
    positions = np.arange(30, dtype=np.float32).reshape(10, 3)
    colours = np.linspace(0, 1, 40, dtype=np.float32).reshape(10, 4)
    frames = frames_of(Particles(positions=positions, colours=colours))
    assert len(frames) == 3  # topic, envelope, payload: no frame of their own
    assert msgpack.unpackb(frames[2])["positions"] == {"dtype": "<f4", "shape": [10, 3], "data": positions.tobytes()}
    _, back = codec.decode(frames)
    assert back.positions.dtype == np.float32 and back.positions.shape == (10, 3)
    np.testing.assert_array_equal(back.colours, colours)


@pytest.mark.parametrize(
    "rows, inline",
    [
        (INLINE_BYTES // 16, (True, True)),
        (INLINE_BYTES // 16 + 1, (True, False)),
        (INLINE_BYTES // 12 + 1, (False, False)),
    ],
)
def test_an_array_over_inline_bytes_travels_as_its_own_frame(rows, inline):
    """Up to INLINE_BYTES an array is in the payload, past it in frame 3 + its index (positions
    take 12 bytes a row, colours 16)."""
    positions = np.arange(rows * 3, dtype=np.float32).reshape(rows, 3)
    colours = np.full((rows, 4), 0.25, np.float32)
    frames = frames_of(Particles(positions=positions, colours=colours))
    payload = msgpack.unpackb(frames[2])
    framed = [a for a, small in zip((positions, colours), inline) if not small]
    assert len(frames) == 3 + len(framed)
    for name, array, small in zip(("positions", "colours"), (positions, colours), inline):
        ref = payload[name]
        assert (ref["data"] if small else frames[3 + ref["__nd__"]]) == array.tobytes()
        assert ("data" in ref, "__nd__" in ref) == (small, not small)
    _, back = codec.decode(frames)
    np.testing.assert_array_equal(back.positions, positions)
    np.testing.assert_array_equal(back.colours, colours)


def test_a_plain_msgpack_reader_gets_the_message_back():
    """messages/README.md: any program with msgpack and numpy can decode a message."""
    import msgpack

    frames = frames_of(pose())
    assert frames[0] == b"/t\x00"
    assert msgpack.unpackb(frames[1]) == ["Pose", 1, "pub:1:x", 7, 123, 0]
    payload = msgpack.unpackb(frames[2])
    assert payload["target"] == "cup" and payload["position"] == [0.1, 0.2, 0.3]


@pytest.mark.parametrize("rows", [10, 2000])
def test_a_plain_msgpack_reader_gets_arrays_back_either_way(rows):
    """The README's recipe, an array in the payload (`data`) or in its own frame (`__nd__`)."""
    positions = np.arange(rows * 3, dtype=np.float32).reshape(rows, 3)
    frames = frames_of(Particles(positions=positions, colours=np.zeros((rows, 4), np.float32)))
    fields = msgpack.unpackb(frames[2])

    def array(ref):
        data = ref["data"] if "data" in ref else frames[3 + ref["__nd__"]]
        return np.frombuffer(data, dtype=ref["dtype"]).reshape(ref["shape"])

    np.testing.assert_array_equal(array(fields["positions"]), positions)


@pytest.mark.parametrize(
    "mutate, field, reason",
    [
        (lambda p: p.pop("target"), "target", "missing field"),
        (lambda p: p.update(target=3), "target", "Expected `str`, got `int`"),
        (lambda p: p.update(position=[1.0, 2.0]), "position", "list of 3"),
        (lambda p: p.update(position=[1.0, float("nan"), 2.0]), "position", "not finite"),
        (lambda p: p.update(orientation=[1.0, 1.0, 0.0, 0.0]), "orientation", "not a unit quaternion"),
        (lambda p: p.update(position=[1.0, True, 2.0]), "position", "list of numbers"),
    ],
)
def test_bad_fields_are_rejected_with_the_field_and_reason(mutate, field, reason):
    import msgpack

    frames = frames_of(pose())
    payload = msgpack.unpackb(frames[2])
    mutate(payload)
    frames[2] = msgpack.packb(payload)
    with pytest.raises(DecodeError) as info:
        codec.decode(frames)
    assert info.value.path == field and reason in info.value.reason


def test_wrong_type_on_a_subscription_is_rejected():
    with pytest.raises(DecodeError, match="Pose on a Particles subscription"):
        codec.decode(frames_of(pose()), Particles)


@pytest.mark.parametrize("expected", [Particles, None])
def test_a_subscription_decoding_keeps_every_check(expected):
    """A typed subscription and an untyped one (a pattern) refuse a newer version, another type,
    a bad payload and a bad array, with their reasons."""
    good = frames_of(Particles(positions=np.zeros((2, 3), np.float32), colours=np.ones((2, 4), np.float32)))
    env, _ = codec.decode(good)
    assert codec.decode_payload(env, good, expected).colours.shape == (2, 4)
    newer = env._replace(version=env.version + 1)
    with pytest.raises(DecodeError, match="newer than this reader"):
        codec.decode_payload(newer, good, expected)
    other = frames_of(pose())
    other_env, _ = codec.decode(other)
    if expected is Particles:
        with pytest.raises(DecodeError, match="Pose on a Particles subscription"):
            codec.decode_payload(other_env, other, expected)
    else:
        assert codec.decode_payload(other_env, other, expected).target == pose().target
    with pytest.raises(DecodeError, match="payload"):
        codec.decode_payload(env, [*good[:2], b"\xc1", *good[3:]], expected)
    nan_colours = frames_of(
        Particles(positions=np.zeros((2, 3), np.float32), colours=np.full((2, 4), np.nan, np.float32)), topic="/t"
    )
    with pytest.raises(DecodeError, match="colours: not finite"):
        codec.decode_payload(env, nan_colours, expected)
    unknown = env._replace(type="NoSuchType")
    with pytest.raises(DecodeError, match="type"):
        codec.decode_payload(unknown, good, expected)


@pytest.mark.parametrize("rows", [10, 2000])  # arrays in the payload, arrays in frames
@pytest.mark.parametrize(
    "dtype, columns, reason",
    [("<f8", 3, r"dtype float64 where float32"), ("<f4", 2, r"shape \({rows}, 2\) where \(N, 3\)")],
)
def test_wrong_array_dtype_or_shape_is_rejected(rows, dtype, columns, reason):
    msg = Particles(positions=np.zeros((rows, 3), np.float32), colours=np.zeros((rows, 4), np.float32))
    msg.positions = np.zeros((rows, columns), dtype)  # set after construction: sent as it is
    with pytest.raises(DecodeError, match=reason.format(rows=rows)):
        codec.decode(frames_of(msg))


@pytest.mark.parametrize("rows", [10, 2000])
def test_an_array_whose_bytes_do_not_fill_its_shape_is_rejected(rows):
    frames = frames_of(Particles(positions=np.zeros((rows, 3), np.float32), colours=np.zeros((rows, 4), np.float32)))
    payload = msgpack.unpackb(frames[2])
    payload["positions"].update(shape=[rows + 1, 3])
    frames[2] = msgpack.packb(payload)
    with pytest.raises(DecodeError, match="positions: array holds"):
        codec.decode(frames)


@pytest.mark.parametrize(
    "ref, reason",
    [
        ({"dtype": "<f4", "shape": [1, 3]}, "expected an array"),
        ({"__nd__": 0, "data": bytes(12), "dtype": "<f4", "shape": [1, 3]}, "expected an array"),
        ({"data": "twelve chars", "dtype": "<f4", "shape": [1, 3]}, "array .data. must be msgpack bin"),
        ({"data": bytes(11), "dtype": "<f4", "shape": [1, 3]}, "array holds 11 bytes"),
        ({"__nd__": 1, "dtype": "<f4", "shape": [1, 3]}, "array frame missing"),
        ({"__nd__": True, "dtype": "<f4", "shape": [1, 3]}, "array frame missing"),
    ],
)
def test_an_array_with_neither_or_both_forms_or_bad_bytes_is_rejected_with_its_reason(ref, reason):
    """One frame is there (index 0)."""
    frames = frames_of(Particles(positions=np.zeros((1, 3), np.float32), colours=np.zeros((1, 4), np.float32)))
    payload = msgpack.unpackb(frames[2])
    payload["positions"] = ref
    bad = [*frames[:2], msgpack.packb(payload), bytes(12)]
    with pytest.raises(DecodeError, match=f"positions: {reason}"):
        codec.decode(bad)


def test_mismatched_particle_arrays_are_rejected():
    msg = Particles(positions=np.zeros((3, 3), np.float32), colours=np.zeros((2, 4), np.float32))
    with pytest.raises(DecodeError, match="2 colours for 3 positions"):
        codec.decode(frames_of(msg))


def test_non_finite_array_values_are_rejected():
    positions = np.zeros((4, 3), np.float32)
    positions[2, 1] = np.inf
    with pytest.raises(DecodeError, match="positions: not finite"):
        codec.decode(frames_of(Particles(positions=positions, colours=np.zeros((4, 4), np.float32))))


# 3.4e38 and 1.7e308: finite float32 and float64 whose top byte is 0x7F or 0xFF, as inf's and
# NaN's is (the small-array screen passes them on to the exact check).
SPECIAL = [np.nan, np.inf, -np.inf, -0.0, 0.0, 1.0, -1e-30, 1.0000001, 1e-45, 3.4e38, -3.4e38, 0.5, 1.7e308, -1.7e308]


def holder_of(spec: Array | Vec) -> type:
    """A record of one field `x` of that spec."""
    return msgspec.defstruct("Holder", [("x", Annotated[np.ndarray, spec])], bases=(Struct,), kw_only=True)


def decode_field(holder: type, wire, frames: list) -> np.ndarray:
    """Field `x` of a holder decoded from its wire value, as codec.decode_payload decodes."""
    decoder = msgspec.msgpack.Decoder(holder, dec_hook=array_hook)
    return decoded(decoder.decode, msgpack.packb({"x": wire}), frames).x


def decoders_of(spec: Array):
    """An array field's decoding, each array (n,) -> the array decoded from its bytes (as a
    column (n, 1)), with the bytes in a frame and in the payload."""
    holder = holder_of(spec)

    def framed(a: np.ndarray) -> tuple[dict, list]:
        return {"__nd__": 0, "dtype": a.dtype.str, "shape": [a.size, 1]}, [a.tobytes()]

    def inline(a: np.ndarray) -> tuple[dict, list]:
        return {"dtype": a.dtype.str, "shape": [a.size, 1], "data": a.tobytes()}, []

    def decode(a: np.ndarray, form=framed) -> np.ndarray:
        return decode_field(holder, *form(a))[:, 0]

    return [functools.partial(decode, form=form) for form in (framed, inline)]


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("size", [1, 7, 512, 513, 40_000])  # either side of the small-array sum
@pytest.mark.parametrize("bounds", [(None, None), (0.0, 1.0), (-1.0, None)])
def test_array_value_checks_agree_with_a_plain_oracle(dtype, size, bounds):
    """Whatever shortcut a check takes (min and max), its verdict is numpy's elementwise one."""
    lo, hi = bounds
    spec = Array((None, 1), dtype, lo=lo, hi=hi)
    rng = np.random.default_rng(size)
    for trial in range(60):
        with np.errstate(over="ignore"):  # 1e300 overflows float32 to inf: also a case
            a = (rng.random(size) * (1.0 if hi else rng.choice([1.0, 1e30, 1e300]))).astype(dtype)
        with np.errstate(over="ignore"):  # 1.7e308 is inf as a float32
            for _ in range(int(rng.integers(0, 3))):
                a[int(rng.integers(0, size))] = rng.choice(SPECIAL)
        with np.errstate(all="ignore"):
            ok = bool(np.isfinite(a).all() and (lo is None or (a >= lo).all()) and (hi is None or (a <= hi).all()))
        for decode in decoders_of(spec):
            if ok:
                assert np.array_equal(decode(a), a), (decode, trial, a)
            else:
                with pytest.raises(DecodeError, match="not finite|values outside"):
                    decode(a)


@pytest.mark.parametrize("dtype", ["<f4", "<f8"])
def test_every_non_finite_bit_pattern_is_refused_and_the_largest_finite_floats_pass(dtype):
    """inf, -inf and NaNs with payloads in every element position are refused; the largest finite
    floats are accepted."""
    spec = Array((None, 1), dtype)
    info = np.finfo(dtype)
    bits = np.dtype(f"<u{info.bits // 8}")
    exponent_all_ones = np.array(np.inf, dtype).view(bits)[()]
    nans = [exponent_all_ones | 1, exponent_all_ones | (exponent_all_ones >> 1), ~bits.type(0)]  # payloads
    bad = [np.array(x, bits).view(dtype)[()] for x in nans] + [np.inf, -np.inf]
    for decode in decoders_of(spec):
        for n in (1, 5, 512, 40_000):  # small arrays screened and summed, large ones by min and max
            for value in bad:
                for where in {0, n // 2, n - 1}:
                    a = np.ones(n, dtype)
                    a[where] = value
                    with pytest.raises(DecodeError, match="not finite"):
                        decode(a)
            for big in (info.max, -info.max, info.max / 2, np.nextafter(info.max / 2, 0, dtype=dtype)):
                a = np.full(n, big, dtype)
                assert np.array_equal(decode(a), a)


@pytest.mark.parametrize("unit, lo, hi", [(False, None, None), (True, None, None), (False, 0.0, 1.0)])
def test_vector_checks_agree_with_numpy(unit, lo, hi):
    """Short vectors are checked in plain Python: the verdicts and values are numpy's."""
    holder = holder_of(Vec(4, unit=unit, lo=lo, hi=hi))
    rng = np.random.default_rng(4)
    for trial in range(400):
        v = rng.normal(size=4) / (2.0 if not unit else 1.0)
        if unit and trial % 2:
            v /= np.linalg.norm(v) * (1 + rng.choice([0.0, 5e-4, 2e-3]))
        value = [float(x) for x in v]
        if trial % 5 == 0:
            value[int(rng.integers(0, 4))] = float(rng.choice(SPECIAL))
        with np.errstate(all="ignore"):
            a = np.array(value)
            norm = np.linalg.norm(a)
            ok = (
                np.isfinite(a).all()
                and (lo is None or a.min() >= lo)
                and (hi is None or a.max() <= hi)
                and (not unit or abs(norm - 1.0) <= 1e-3)
            )
        if ok:
            np.testing.assert_allclose(decode_field(holder, value, []), a / norm if unit else a, rtol=1e-15)
        else:
            with pytest.raises(DecodeError, match="x: (not finite|component outside|not a unit)"):
                decode_field(holder, value, [])


def test_random_bytes_only_ever_raise_decode_error():
    rng = np.random.default_rng(1)
    good = frames_of(pose())
    for i in range(3000):
        frames = [bytes(f) for f in good]
        k = int(rng.integers(0, 3))
        if i % 3 == 0:
            frames[k] = rng.bytes(int(rng.integers(0, 40)))
        elif i % 3 == 1:  # truncate a frame
            frames[k] = frames[k][: int(rng.integers(0, len(frames[k]) + 1))]
        else:  # flip bytes
            b = bytearray(frames[k])
            for _ in range(3):
                if b:
                    b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
            frames[k] = bytes(b)
        try:
            codec.decode(frames[: int(rng.integers(0, 4))] if i % 7 == 0 else frames)
        except DecodeError:
            pass


def test_json_schema_describes_every_field():
    for cls in REGISTRY.values():
        schema = cls.json_schema()
        assert schema["title"] == cls.TYPE
        assert set(schema["properties"]) == set(cls.__struct_fields__)
        assert "header" in schema["properties"]


def test_declared_topics_resolve_families():
    assert topics.known("/liquid/ripples/tank").name == "/liquid/ripples/tank"
    assert topics.known("/liquid/ripples/tank").type.TYPE == "HeightField"
    assert topics.known("/colour/summary").type.TYPE == "ColourSummary"
    assert topics.known("/nope") is None


def test_a_record_made_in_code_sends_its_arrays_as_their_fields_dtype_c_ordered():
    positions = np.arange(12, dtype=np.float64).reshape(3, 4).T[:, :3]  # (4, 3) float64, not C-ordered
    msg = Particles(positions=positions, colours=np.ones((4, 4), np.float32)[:, ::-1])
    assert msg.positions.dtype == np.float32 and msg.positions.flags.c_contiguous and msg.colours.flags.c_contiguous
    np.testing.assert_array_equal(codec.decode(frames_of(msg))[1].positions, positions)
