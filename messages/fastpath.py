"""Compiled codecs: a msgspec type and a generated encoder from each record's field specs.

The specs (fields.py, `Struct.from_wire`) are the reference decoder: they give every reason a
message is refused. This is a fast path in front of them for well-formed payloads. msgspec checks
in C what it can express (types, bounds, lengths, choices); what it cannot (array frames, unit
quaternions, cross-field checks) is then done by the same spec methods the reference uses. A
payload the fast path refuses goes to the reference decoder, which accepts it or says why not;
the fast path is never more lenient than the reference (tests/messages/test_fastpath.py).

Encoding has no reference to fall back to: a generated `to_wire` per record (plain fields cast
inline, the others through their spec's encode, as `Struct.wire_by_specs` does) and msgspec's
encoder, which writes the bytes msgpack.packb writes (tested).

Why: the reference is a few Python calls per field, and a node woken for one message runs them
with cold caches. Cold, on the demo recording's messages: ContainerStates decoded in 78 µs
instead of 123, Inflow 84 instead of 149, Pose 32 instead of 47; encoding 20-25 % less.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from math import prod
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from .fields import (
    DATA_KEY,
    INLINE_BYTES,
    ND_KEY,
    SMALL_ARRAY,
    Array,
    Bool,
    Float,
    Int,
    ListOf,
    Optional,
    Plain,
    Spec,
    Str,
    Vec,
)

#: What the fast path raises on a payload it does not take (the reference decoder then judges it).
REFUSED = (msgspec.DecodeError, ValueError, TypeError)

#: Frame 1: [type, version, publisher, seq, t_pub, flags], exact types (a bool is not a seq).
ENVELOPE = msgspec.msgpack.Decoder(tuple[str, int, str, int, int, int])
#: Plain values to msgpack (codec.encode).
ENCODER = msgspec.msgpack.Encoder()

# A converter turns the msgspec value of a field into the record's value: (value, frames) -> value.
Converter = Callable[[Any, list], Any]


_ARRAY_REFS: dict[tuple, type] = {}


def _array_ref(spec: Array) -> type:
    """The msgspec Struct of an array field on the wire (messages/README.md): the field's own
    dtype string, a shape of its rank with its fixed axes, and a frame index or the bytes
    themselves (a view of the payload, not a copy), all checked in C but the choice of one of
    the last two (`buffer`). Another spelling of the dtype goes to the reference decoder."""
    key = (spec._dtype_str, spec.shape)
    if key not in _ARRAY_REFS:
        axes = tuple(Annotated[int, msgspec.Meta(ge=0)] if n is None else Literal[n] for n in spec.shape)
        _ARRAY_REFS[key] = msgspec.defstruct(
            "ArrayRef",
            [
                ("dtype", Literal[spec._dtype_str]),
                ("shape", tuple[axes] if axes else tuple[()]),
                ("index", Annotated[int, msgspec.Meta(ge=0)], -1),
                ("data", memoryview | None, None),
            ],
            rename={"index": ND_KEY},
        )
    return _ARRAY_REFS[key]


# An array's bytes from its reference `{r}`: its frame or its data, whichever it has (None:
# neither or both, which `Array.array_in` refuses). `buffer` below, and inline in the generated
# decoders (_BUFFER).
_BUFFER_OF = (
    "{r}.data if {r}.index < 0 else memoryview(frames[{r}.index])"
    " if {r}.data is None and {r}.index < len(frames) else None"
)


def _float(spec: Float) -> Any:
    # A finite float is one within +-max: NaN and inf fail a bound.
    lo = spec.lo if spec.lo is not None else (-sys.float_info.max if spec.finite else None)
    hi = spec.hi if spec.hi is not None else (sys.float_info.max if spec.finite else None)
    return float if lo is None and hi is None else Annotated[float, msgspec.Meta(ge=lo, le=hi)]


def _wire(spec: Spec) -> tuple[Any, Converter | None]:
    """The msgspec annotation of a field and its converter (None where the value is kept as is)."""
    if isinstance(spec, Float):
        return _float(spec), None
    if isinstance(spec, Int):
        return (int if spec.lo is None else Annotated[int, msgspec.Meta(ge=spec.lo)]), None
    if isinstance(spec, Bool):
        return bool, None
    if isinstance(spec, Str):
        return (str if spec.choices is None else Literal[spec.choices]), None
    if isinstance(spec, Vec):
        items = Annotated[list[float], msgspec.Meta(min_length=spec.n, max_length=spec.n)]
        return items, lambda value, frames: spec.finish(value, "")  # finite, bounds, unit
    if isinstance(spec, Array):
        return _array_ref(spec), lambda ref, frames: spec.array_in(
            buffer(ref, frames), ref.shape, spec._dtype, prod(ref.shape), ""
        )
    if isinstance(spec, Optional):
        inner, convert = _wire(spec.inner)
        if convert is None:
            return inner | None, None
        return inner | None, lambda value, frames: None if value is None else convert(value, frames)
    if isinstance(spec, ListOf):
        inner, convert = _wire(spec.inner)
        items = Annotated[list[inner], msgspec.Meta(max_length=spec.max_items)]
        if convert is None:
            return items, None
        return items, lambda values, frames: [convert(v, frames) for v in values]
    if isinstance(spec, Plain):
        return Any, lambda value, frames: spec.decode(value, frames, "")
    from .base import StructSpec  # here: base imports this module

    if isinstance(spec, StructSpec):
        return _record(spec.cls)
    raise TypeError(f"no fast path for {spec!r}")


_RECORDS: dict[type, tuple[type, Converter]] = {}
_FIELDS: dict[type, tuple[list[str], dict[str, Converter]]] = {}


def _record(cls: type) -> tuple[type, Converter]:
    """The msgspec Struct of a record class and the converter that builds the record from it."""
    if cls in _RECORDS:
        return _RECORDS[cls]
    fields, converters = [], {}
    for name, spec in cls.specs().items():
        wire_type, convert = _wire(spec)
        fields.append((name, wire_type))
        if convert is not None:
            converters[name] = convert
    # Every field required: a payload that leaves one to its default goes to the reference.
    wire = msgspec.defstruct(f"{cls.__name__}Wire", fields)
    _RECORDS[cls] = wire, _converter(cls, [n for n, _ in fields], converters)
    _FIELDS[cls] = [n for n, _ in fields], converters
    return _RECORDS[cls]


def _converter(
    cls: type, names: list[str], converters: dict[str, Converter], decode: Callable[[bytes], Any] | None = None
) -> Callable:
    """The record from its msgspec value, generated: `convert(wire, frames)`, or with `decode`
    (a msgspec decode) `convert(payload, frames)`, which decodes first. A small finite-only
    float array is screened inline (_SCREENED); other array and vector fields call their spec's
    check directly: a converter in between is one more Python call (2-3 µs in a node woken for
    one message); so is a nested record of plain fields (every header), built inline."""
    from .base import Struct, StructSpec  # here: base imports this module

    namespace = {
        "new": object.__new__,
        "cls": cls,
        "decode": decode,
        "prod": prod,
        "ndarray": np.ndarray,
        "SMALL": SMALL_ARRAY,
    }
    items, nested = [], []
    for n in names:
        spec = cls.specs()[n]
        if isinstance(spec, StructSpec) and not _FIELDS[spec.cls][1] and spec.cls.check is Struct.check:
            namespace[f"k_{n}"] = spec.cls
            fields = ", ".join(f"{m!r}: w.{n}.{m}" for m in _FIELDS[spec.cls][0])
            nested.append(f"    r_{n} = new(k_{n})\n    r_{n}.__dict__ = {{{fields}}}\n")
            items.append(f"{n!r}: r_{n}")
        elif isinstance(spec, Array):
            namespace[f"c_{n}"], namespace[f"d_{n}"] = spec.array_in, spec._dtype
            nested.append(_BUFFER.format(n=n))
            if spec._top_byte is None:
                items.append(f"{n!r}: c_{n}(b_{n}, ref_{n}.shape, d_{n}, prod(ref_{n}.shape), '')")
            else:
                count = " * ".join(f"shape[{i}]" if axis is None else str(axis) for i, axis in enumerate(spec.shape))
                nested.append(_SCREENED.format(n=n, size=spec._dtype.itemsize, top=spec._top_byte, count=count or "1"))
                items.append(f"{n!r}: a_{n}")
        elif isinstance(spec, Vec):
            namespace[f"c_{n}"] = spec.finish  # finite, bounds, unit
            items.append(f"{n!r}: c_{n}(w.{n}, '')")
        elif n in converters:
            namespace[f"c_{n}"] = converters[n]
            items.append(f"{n!r}: c_{n}(w.{n}, frames)")
        else:
            items.append(f"{n!r}: w.{n}")
    check = "" if cls.check is Struct.check else "\n    obj.check()"
    head = "def convert(payload, frames):\n    w = decode(payload)\n" if decode else "def convert(w, frames):\n"
    source = (
        f"{head}{''.join(nested)}    obj = new(cls)\n    obj.__dict__ = {{{', '.join(items)}}}{check}\n    return obj\n"
    )
    return _generated(source, namespace)


# An array field's bytes, inline (_BUFFER_OF).
_BUFFER = "    ref_{n} = w.{n}\n    b_{n} = " + _BUFFER_OF.format(r="ref_{n}") + "\n"

# A small finite-only float array, screened inline (each Python call costs microseconds when a
# node wakes for one message): an element can only be inf or NaN if its top byte holds the
# exponent's top 7 bits all set, 0x7F or 0xFF, which no finite float32 under 2**127 (float64
# under 2**1023) has. Two byte searches, a third of a Python sum's cost cold. An array that is
# missing, of the wrong byte count, large, or has such a byte goes to `Array.array_in`, which
# judges it exactly; msgspec has checked the dtype and shape.
_SCREENED = """\
    shape = ref_{n}.shape
    count = {count}
    if (b_{n} is not None and count <= SMALL and b_{n}.nbytes == {size} * count
            and 0x7F not in (t := bytes(b_{n})[{top}::{size}]) and 0xFF not in t):
        a_{n} = ndarray(shape, d_{n}, b_{n})
    else:
        a_{n} = c_{n}(b_{n}, shape, d_{n}, count, '')
"""

_CASTS = {Float: "float", Int: "int", Str: "str", Bool: "bool"}


def to_wire(cls: type, other: Callable[[Any, list], dict]) -> Callable[[Any, list], dict]:
    """The record's wire map: `to_wire(record, frames)`, generated from its specs. Plain fields
    are cast inline, and so are those of a nested record of plain fields (every header) and
    array fields (their buffers go to `frames`); the others call their spec's encode. A record
    of a subclass, which inherits this function but may have more fields, goes to ``other``."""
    from .base import StructSpec  # here: base imports this module

    items, namespace = [], {"cls": cls, "other": other, "contiguous": np.ascontiguousarray, "INLINE": INLINE_BYTES}
    for name, spec in cls.specs().items():
        cast = _CASTS.get(type(spec))
        if cast:
            items.append(f"{name!r}: {cast}(self.{name})")
        elif isinstance(spec, Array):
            # Array.encode, inline: a small array's bytes in the payload, a larger one's buffer
            # appended to `frames` and its reference in the payload (`append` gives None, so
            # `or` gives the index).
            namespace[f"d_{name}"], namespace[f"s_{name}"] = spec._dtype, spec._dtype_str
            a = f"a_{name}"
            items.append(
                f"{name!r}: {{'dtype': s_{name}, 'shape': list({a}.shape), {DATA_KEY!r}: {a}.data}} "
                f"if ({a} := contiguous(self.{name}, dtype=d_{name})).nbytes <= INLINE else "
                f"{{{ND_KEY!r}: frames.append({a}) or len(frames) - 1, 'dtype': s_{name}, "
                f"'shape': list({a}.shape)}}"
            )
        elif isinstance(spec, StructSpec) and all(type(s) in _CASTS for s in spec.cls.specs().values()):
            namespace[f"e_{name}"], namespace[f"k_{name}"] = spec.encode, spec.cls
            plain = ", ".join(f"{m!r}: {_CASTS[type(s)]}(self.{name}.{m})" for m, s in spec.cls.specs().items())
            items.append(f"{name!r}: {{{plain}}} if type(self.{name}) is k_{name} else e_{name}(self.{name}, frames)")
        else:
            namespace[f"e_{name}"] = spec.encode
            items.append(f"{name!r}: e_{name}(self.{name}, frames)")
    source = (
        "def to_wire(self, frames):\n    if type(self) is not cls:\n        return other(self, frames)\n"
        f"    return {{{', '.join(items)}}}\n"
    )
    return _generated(source, namespace)


def _generated(source: str, namespace: dict) -> Callable:
    """A function from its source (as dataclasses generates __init__): one expression per field,
    no loop, because each Python call and loop turn costs microseconds in a node woken for one
    message. The source is built from field names only."""
    exec(source, namespace)  # noqa: S102
    return namespace[source[4 : source.index("(")]]


#: `buffer(ref, frames)`: an array's bytes from its reference (_BUFFER_OF), for the converters
#: of arrays in lists and optional fields.
buffer = _generated(f"def buffer(ref, frames):\n    return {_BUFFER_OF.format(r='ref')}\n", {})

_DECODERS: dict[type, Callable[[bytes, list], Any] | None] = {}


def decoder(cls: type) -> Callable[[bytes, list], Any] | None:
    """`decode(payload, array_frames)` for a message class (None if it has no fast path)."""
    if cls not in _DECODERS:
        try:
            wire, _ = _record(cls)
        except TypeError:
            _DECODERS[cls] = None
        else:
            _DECODERS[cls] = _converter(cls, *_FIELDS[cls], decode=msgspec.msgpack.Decoder(wire).decode)
    return _DECODERS[cls]


__all__ = ["ENCODER", "ENVELOPE", "REFUSED", "decoder", "to_wire"]
