"""Typed records: structs, messages with a header, the type registry and JSON Schema export.

A message type is a keyword-only dataclass whose annotations say how each field is checked::

    @register
    @dataclass(kw_only=True)
    class Pose(Message):
        TYPE = "Pose"
        target: str
        position: Vec3
        orientation: Quat

Plain ``str``/``int``/``float``/``bool`` annotations get the default spec; ``Annotated[T, spec]``
gives an explicit one; a nested :class:`Struct` subclass, ``list[...]`` and ``X | None`` nest.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar

import numpy as np

from . import fastpath
from .fields import (
    Array,
    Bool,
    DecodeError,
    Float,
    Int,
    ListOf,
    Optional,
    Plain,
    Spec,
    Str,
    Vec,
)

Vec3 = Annotated[np.ndarray, Vec(3)]
Vec4 = Annotated[np.ndarray, Vec(4)]
Quat = Annotated[np.ndarray, Vec(4, unit=True)]
Rgba = Annotated[np.ndarray, Vec(4, lo=0.0, hi=1.0)]
NonNegative = Annotated[float, Float(lo=0.0)]
Stamp = Annotated[int, Int(lo=0)]

_SIMPLE = {str: Str(), int: Int(), float: Float(), bool: Bool(), dict: Plain(dict), list: Plain(list)}


class Struct:
    """A nested record (no header). Subclasses are keyword-only dataclasses."""

    _specs: ClassVar[dict[str, Spec]]

    @classmethod
    def specs(cls) -> dict[str, Spec]:
        """Field name -> spec, resolved once from the annotations."""
        if "_specs" not in cls.__dict__:
            hints = typing.get_type_hints(cls, include_extras=True)
            cls._specs = {f.name: spec_of(hints[f.name]) for f in dataclasses.fields(cls)}
        return cls._specs

    def to_wire(self, frames: list) -> dict:
        """The fields as msgpack-ready values (arrays appended to `frames`, referenced)."""
        cls = type(self)
        if "to_wire" in cls.__dict__:  # a class with its own, calling this one
            return self.wire_by_specs(frames)
        cls.to_wire = fastpath.to_wire(cls, Struct.to_wire)  # first use: generated, replaces this
        return cls.to_wire(self, frames)

    def wire_by_specs(self, frames: list) -> dict:
        """The reference encoder: each field through its spec's encode (what fastpath inlines)."""
        return {name: spec.encode(getattr(self, name), frames) for name, spec in self.specs().items()}

    @classmethod
    def _decoders(cls, path: str) -> tuple[tuple[str, Spec, bool, str], ...]:
        """(name, spec, required, field path) per field, computed once per path: decoding is
        on the hot path, and a nested struct sits at the same path in every message."""
        tables = cls.__dict__.get("_decoder_tables")
        if tables is None:
            tables = cls._decoder_tables = {}
        table = tables.get(path)
        if table is None:
            table = tables[path] = tuple(
                (
                    f.name,
                    cls.specs()[f.name],
                    f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING,
                    f"{path}.{f.name}" if path else f.name,
                )
                for f in dataclasses.fields(cls)
            )
            if len(tables) > 4096:  # paths with list indices: keep the cache bounded
                tables.clear()
        return table

    @classmethod
    def from_wire(cls, value: Any, frames: list, path: str = "") -> Struct:
        if not isinstance(value, dict):
            raise DecodeError(path, f"expected a map, got {type(value).__name__}")
        kwargs = {}
        for name, spec, required, field_path in cls._decoders(path):
            if name in value:
                kwargs[name] = spec.decode(value[name], frames, field_path)
            elif required:
                raise DecodeError(field_path, "missing field")
        obj = _with_fields(cls, kwargs) if len(kwargs) == len(cls.specs()) else cls(**kwargs)
        obj.check()
        return obj

    def check(self) -> None:
        """Cross-field checks (e.g. matching array shapes); raise DecodeError. Override."""

    def to_plain(self) -> dict:
        """The fields as plain Python values (arrays as nested lists), for JSON output."""
        return {name: _plain(getattr(self, name)) for name in self.specs()}

    @classmethod
    def from_plain(cls, data: dict) -> Struct:
        """A message from plain values (JSON), with the same checks as on the wire."""
        frames: list = []
        return cls.from_wire(StructSpec(cls=cls).encode(data, frames), frames)

    @classmethod
    def json_schema(cls) -> dict:
        specs = cls.specs()
        required = [
            f.name
            for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ]
        return {"type": "object", "properties": {n: s.schema() for n, s in specs.items()}, "required": required}

    @classmethod
    def example(cls) -> dict:
        """A plain dict of valid field values (what `topic pub` accepts)."""
        return {n: _plain(s.example()) for n, s in cls.specs().items()}


@dataclass(kw_only=True)
class StructSpec(Spec):
    """Spec for a nested Struct."""

    cls: type

    def encode(self, value, frames):
        if isinstance(value, dict):  # plain input (`topic pub` JSON): checked again on decode
            return {n: s.encode(value[n], frames) for n, s in self.cls.specs().items() if n in value}
        return value.to_wire(frames)

    def decode(self, value, frames, path):
        return self.cls.from_wire(value, frames, path)

    def schema(self):
        return self.cls.json_schema()

    def example(self):
        return self.cls.example()


@dataclass(kw_only=True)
class Header(Struct):
    """Every message's header: stamp (ns, graph clock), per-publisher seq, frame name."""

    stamp: Stamp = 0
    seq: Annotated[int, Int(lo=0)] = 0
    frame: str = "world"

    def to_wire(self, frames: list) -> dict:
        # Every message's; a generated to_wire (fastpath.py) writes the same casts inline.
        return {"stamp": int(self.stamp), "seq": int(self.seq), "frame": str(self.frame)}

    @classmethod
    def from_wire(cls, value: Any, frames: list, path: str = "") -> Header:
        # Every message has one: accept a well-formed header in a few checks, and leave the
        # reasons for anything else to the general path.
        if type(value) is dict and len(value) == 3:
            stamp, seq, frame = value.get("stamp"), value.get("seq"), value.get("frame")
            if type(stamp) is int and type(seq) is int and type(frame) is str and stamp >= 0 and seq >= 0:
                return _with_fields(cls, value)
        return super().from_wire(value, frames, path)


@dataclass(kw_only=True)
class Message(Struct):
    """A top-level message: a Struct with a header, a type name and a version."""

    TYPE: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
    header: Header = field(default_factory=Header)

    @classmethod
    def json_schema(cls) -> dict:
        schema = super().json_schema()
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": cls.TYPE,
            "description": (cls.__doc__ or "").strip().splitlines()[0],
            "x-liquidlab-version": cls.VERSION,
        } | schema


def _with_fields(cls: type, values: dict) -> Struct:
    """A record of `cls` whose every field is in `values` (decoded, checked, owned by the caller).

    The dataclass __init__ would only assign them, and as a Python call it costs microseconds
    when a node wakes for one message; records here have no __post_init__ (tested).
    """
    obj = object.__new__(cls)
    obj.__dict__ = values
    return obj


REGISTRY: dict[str, type[Message]] = {}


def register(cls: type[Message]) -> type[Message]:
    """Add a message type to the registry (by its TYPE name)."""
    if not cls.TYPE or cls.TYPE in REGISTRY:
        raise ValueError(f"message type name {cls.TYPE!r} missing or taken")
    cls.specs()  # resolve now: a bad annotation fails at import, not on the first message
    REGISTRY[cls.TYPE] = cls
    return cls


def lookup(type_name: str) -> type[Message]:
    """The registered message class for a type name; KeyError naming the choices."""
    try:
        return REGISTRY[type_name]
    except KeyError:
        raise KeyError(f"unknown message type {type_name!r} (known: {', '.join(sorted(REGISTRY))})") from None


def spec_of(hint: Any) -> Spec:
    """The spec for an annotation."""
    if typing.get_origin(hint) is Annotated:
        return typing.get_args(hint)[1]
    if hint in _SIMPLE:
        return _SIMPLE[hint]
    if isinstance(hint, type) and issubclass(hint, Struct):
        return StructSpec(cls=hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        return ListOf(spec_of(args[0]))
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        (inner,) = [a for a in args if a is not type(None)]
        return Optional(spec_of(inner))
    raise TypeError(f"no field spec for annotation {hint!r}")


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Struct):
        return value.to_plain()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


__all__ = [
    "Array",
    "Bool",
    "DecodeError",
    "Float",
    "Header",
    "Int",
    "Message",
    "NonNegative",
    "Optional",
    "Quat",
    "REGISTRY",
    "Rgba",
    "Stamp",
    "Str",
    "Struct",
    "Vec",
    "Vec3",
    "Vec4",
    "lookup",
    "register",
    "spec_of",
]
