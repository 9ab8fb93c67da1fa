"""Field specifications: how each message field is checked, encoded and described.

A spec turns a Python value into a msgpack-ready value on encode (a small array becomes msgpack
bin, a larger one a reference to an out-of-band frame), checks and normalises a wire value on
decode, and describes itself as JSON Schema. Decoding never trusts the wire: every failure raises
:class:`DecodeError` naming the field path and the reason.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Key that marks an array stored in an out-of-band frame (see messages/README.md).
ND_KEY = "__nd__"
#: Key of an array's bytes carried in the payload itself, as msgpack bin.
DATA_KEY = "data"
#: Arrays of at most this many bytes travel in the payload: each frame of a multipart message
#: costs every hop (sender, hub, capture, receiver) a few microseconds, and a few KB copied cost
#: less. Paired through the hub, two arrays in the payload against two frames: -3.8 µs for 1 KB
#: of arrays, -7.2 for 4 KB, +0.2 for 8 KB, 0.0 for 28 KB (README, graph section). Larger ones
#: keep their own zero-copy frame.
INLINE_BYTES = 4096


class DecodeError(ValueError):
    """A message from the wire that cannot be accepted, with the field path and the reason."""

    def __init__(self, path: str, reason: str):
        super().__init__(f"{path}: {reason}" if path else reason)
        self.path = path
        self.reason = reason


class Spec:
    """Base of all field specs."""

    def encode(self, value: Any, frames: list) -> Any:
        return value

    def decode(self, value: Any, frames: list, path: str) -> Any:
        raise NotImplementedError

    def schema(self) -> dict:
        raise NotImplementedError

    def example(self) -> Any:
        """A valid value, for `msg show` templates and tests."""
        raise NotImplementedError


def _fail(path: str, reason: str):
    raise DecodeError(path, reason)


@dataclass(frozen=True)
class Float(Spec):
    """A float; finite unless ``finite=False``; optional bounds (inclusive)."""

    finite: bool = True
    lo: float | None = None
    hi: float | None = None

    def encode(self, value, frames):
        return float(value)

    def decode(self, value, frames, path):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(path, f"expected a number, got {type(value).__name__}")
        value = float(value)
        if self.finite and not math.isfinite(value):
            _fail(path, f"not finite ({value})")
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            _fail(path, f"{value} outside [{self.lo}, {self.hi}]")
        return value

    def schema(self):
        s: dict = {"type": "number"}
        if self.lo is not None:
            s["minimum"] = self.lo
        if self.hi is not None:
            s["maximum"] = self.hi
        return s

    def example(self):
        return 0.0 if self.lo is None else float(self.lo)


@dataclass(frozen=True)
class Int(Spec):
    """An integer (msgpack int; bools are refused)."""

    lo: int | None = None

    def encode(self, value, frames):
        return int(value)

    def decode(self, value, frames, path):
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(path, f"expected an integer, got {type(value).__name__}")
        if self.lo is not None and value < self.lo:
            _fail(path, f"{value} below {self.lo}")
        return value

    def schema(self):
        return {"type": "integer"} | ({"minimum": self.lo} if self.lo is not None else {})

    def example(self):
        return 0 if self.lo is None else self.lo


@dataclass(frozen=True)
class Bool(Spec):
    def decode(self, value, frames, path):
        if not isinstance(value, bool):
            _fail(path, f"expected a boolean, got {type(value).__name__}")
        return value

    def encode(self, value, frames):
        return bool(value)

    def schema(self):
        return {"type": "boolean"}

    def example(self):
        return False


@dataclass(frozen=True)
class Str(Spec):
    choices: tuple[str, ...] | None = None

    def decode(self, value, frames, path):
        if not isinstance(value, str):
            _fail(path, f"expected a string, got {type(value).__name__}")
        if self.choices is not None and value not in self.choices:
            _fail(path, f"{value!r} is not one of {', '.join(self.choices)}")
        return value

    def encode(self, value, frames):
        return str(value)

    def schema(self):
        return {"type": "string"} | ({"enum": list(self.choices)} if self.choices else {})

    def example(self):
        return self.choices[0] if self.choices else ""


@dataclass(frozen=True)
class Vec(Spec):
    """A short fixed-length float vector, sent inline as a msgpack array.

    Decodes to a float64 ndarray of shape (n,). ``unit=True`` makes it a quaternion-like unit
    vector: the norm must be within ``unit_tol`` of 1 and the value is normalised.
    ``lo``/``hi`` bound every component (colours in [0, 1]).
    """

    n: int
    unit: bool = False
    unit_tol: float = 1e-3
    lo: float | None = None
    hi: float | None = None

    def encode(self, value, frames):
        return np.asarray(value, dtype=np.float64).ravel().tolist()  # Python floats, for msgpack

    def decode(self, value, frames, path):
        # Checked in plain Python: for a few numbers that is several times cheaper than numpy's
        # ufuncs, whose code is cold when a node wakes for one message (~20 µs a call).
        if not isinstance(value, (list, tuple)) or len(value) != self.n:
            _fail(path, f"expected a list of {self.n} numbers")
        for x in value:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                _fail(path, f"expected a list of {self.n} numbers")
        return self.finish([float(x) for x in value], path)

    def finish(self, values: list[float], path: str) -> np.ndarray:
        """The vector from its n floats: finite, within bounds, normalised if a unit vector."""
        if not all(map(math.isfinite, values)):
            _fail(path, "not finite")
        if (self.lo is not None and min(values) < self.lo) or (self.hi is not None and max(values) > self.hi):
            _fail(path, f"component outside [{self.lo}, {self.hi}]")
        if self.unit:
            norm = math.hypot(*values)  # no overflow, however large the components
            if abs(norm - 1.0) > self.unit_tol:
                _fail(path, f"not a unit quaternion (norm {norm:.6g})")
            values = [x / norm for x in values]
        return np.array(values)

    def schema(self):
        item: dict = {"type": "number"}
        if self.lo is not None:
            item["minimum"] = self.lo
        if self.hi is not None:
            item["maximum"] = self.hi
        return {"type": "array", "items": item, "minItems": self.n, "maxItems": self.n}

    def example(self):
        if self.unit:
            return [1.0] + [0.0] * (self.n - 1)
        return [0.0 if self.lo is None else float(self.lo)] * self.n


@dataclass(frozen=True)
class Array(Spec):
    """A numpy array: in the payload when small, else its own zero-copy ZeroMQ frame.

    ``shape`` has one entry per axis: an int fixes the axis length, None lets it vary;
    ``same_as`` names axes that must equal another array field's (checked by the message).
    The payload holds ``{"dtype": str, "shape": [...], "data": bin}`` for an array of at most
    INLINE_BYTES, else ``{"__nd__": frame_index, "dtype": str, "shape": [...]}`` with the bytes
    in frame ``3 + frame_index`` of the multipart message; C order either way. Both decode.
    """

    shape: tuple[int | None, ...]
    dtype: str
    finite: bool = True
    lo: float | None = None
    hi: float | None = None

    def encode(self, value, frames):
        arr = np.ascontiguousarray(value, dtype=self._dtype)
        if arr.nbytes <= INLINE_BYTES:
            return {"dtype": self._dtype_str, "shape": list(arr.shape), DATA_KEY: arr.data}
        frames.append(arr)
        return {ND_KEY: len(frames) - 1, "dtype": self._dtype_str, "shape": list(arr.shape)}

    def __post_init__(self):
        # Resolved once: np.dtype() costs microseconds, and decoding is on every message's path.
        object.__setattr__(self, "_dtype", np.dtype(self.dtype))
        object.__setattr__(self, "_checks_values", self.finite or self.lo is not None or self.hi is not None)
        object.__setattr__(self, "_hi_bits", _bits_limit(self._dtype, self.lo, self.hi))
        object.__setattr__(self, "_dtype_str", self._dtype.str)  # dtype.str builds a new string each use
        # Finite-only float fields: a small array is screened on its elements' top bytes (array_at).
        finite_only = self.finite and self.lo is None and self.hi is None and self._dtype.kind == "f"
        object.__setattr__(self, "_top_byte", _top_byte(self._dtype) if finite_only else None)

    def decode(self, value, frames, path):
        if not isinstance(value, dict) or (ND_KEY in value) == (DATA_KEY in value):
            _fail(path, f"expected an array: {ND_KEY!r} (a frame) or {DATA_KEY!r} (its bytes), one of them")
        if DATA_KEY in value:
            data = value[DATA_KEY]
            if not isinstance(data, (bytes, memoryview)):
                _fail(path, f"array {DATA_KEY!r} must be msgpack bin")
            buf = memoryview(data)
        else:
            buf = self.frame_at(frames, value[ND_KEY], path)
        return self.from_ref(buf, value.get("shape"), value.get("dtype"), path)

    @staticmethod
    def frame_at(frames, index, path) -> memoryview:
        """The frame of a reference's index, checked (an int >= 0 of a frame that exists)."""
        if type(index) is not int or not 0 <= index < len(frames):  # exact: a bool is no index
            _fail(path, "array frame missing")
        return memoryview(frames[index])

    def from_ref(self, buf: memoryview, shape, name, path) -> np.ndarray:
        """The array of a reference's bytes, shape and dtype name, checked."""
        if not isinstance(shape, list) or len(shape) != len(self.shape):
            _fail(path, f"bad array shape {shape!r} where {self._shape_text()} is required")
        count = 1
        for want, got in zip(self.shape, shape):
            if type(got) is not int or got < 0 or (want is not None and got != want):
                _fail(path, f"shape {tuple(shape)} where {self._shape_text()} is required")
            count *= got
        dtype = self._dtype if name == self._dtype_str else self._wire_dtype(name, path)
        # The shape as a tuple: numpy converts a list through its generic sequence path, ~8 µs
        # more when cold.
        return self.array_in(buf, tuple(shape), dtype, count, path)

    def array_in(self, buf: memoryview | None, shape: tuple, dtype: np.dtype, count: int, path: str) -> np.ndarray:
        """The array in ``buf`` (a frame or a payload's bin; None: neither was there) of a
        checked shape, dtype and element count, with its byte count and values checked
        (fastpath.py calls this directly, for the arrays its screen does not pass)."""
        if buf is None:
            _fail(path, "array frame missing")
        if buf.nbytes != dtype.itemsize * count:
            _fail(path, f"array holds {buf.nbytes} bytes, shape {shape} needs {dtype.itemsize * count}")
        arr = np.ndarray(shape, dtype, buf)  # one call: frombuffer + reshape cost twice as much cold
        if count and self._checks_values and dtype.kind in "fiu":
            self._check_values(arr, buf, path)
        return arr

    def _wire_dtype(self, name, path) -> np.dtype:
        """The wire's dtype string, which must name this field's dtype (any spelling numpy reads)."""
        if name == self._dtype_str:  # what every encoder here writes: no parsing
            return self._dtype
        if not isinstance(name, str):  # numpy reads lists and dicts as record dtypes, or raises ValueError
            _fail(path, f"bad dtype {name!r}")
        try:
            wire = np.dtype(name)
        except (TypeError, ValueError, SyntaxError):
            _fail(path, f"bad dtype {name!r}")
        if wire != self._dtype:
            _fail(path, f"dtype {wire} where {self._dtype} is required")
        return wire

    def _check_values(self, arr: np.ndarray, buf: memoryview, path: str) -> None:
        """Finiteness and bounds of every element, in as few passes as the spec needs."""
        if self.lo is None and self.hi is None:
            # A small array: one pass of a sum, finite only if every element is (an overflowing
            # sum of finite values is judged by min and max below). A large one goes straight to
            # min and max: two SIMD passes take about half the time of numpy's pairwise sum (400 KB
            # of float32: 11 against 20 µs, medians of 15 alternated timings).
            if arr.dtype.kind != "f" or (arr.size <= SMALL_ARRAY and math.isfinite(_sum(arr, buf))):
                return
        elif self._hi_bits is not None and arr.dtype == self._dtype:
            # One pass for [0, hi]: non-negative floats order as their bit patterns, and a sign
            # bit or a NaN makes the pattern greater than hi's (-0.0 is judged below).
            if np.maximum.reduce(arr.view(self._hi_bits.dtype), axis=None) <= self._hi_bits:
                return
        low, high = arr.min(), arr.max()  # NaN if any element is, inf if any is
        if self.finite and arr.dtype.kind == "f" and not (np.isfinite(low) and np.isfinite(high)):
            _fail(path, "not finite")
        if (self.lo is not None and not low >= self.lo) or (self.hi is not None and not high <= self.hi):
            _fail(path, f"values outside [{self.lo}, {self.hi}]")

    def _shape_text(self):
        return "(" + ", ".join("N" if n is None else str(n) for n in self.shape) + ")"

    def schema(self):
        dtype = {"const": np.dtype(self.dtype).str}
        shape = {
            "type": "array",
            "items": {"type": "integer"},
            "minItems": len(self.shape),
            "maxItems": len(self.shape),
        }
        return {
            "type": "object",
            "description": f"numpy array {self._shape_text()} {np.dtype(self.dtype).str}: its bytes as msgpack bin "
            f"in {DATA_KEY!r}, or in frame 3 + {ND_KEY} (messages/README.md)",
            "oneOf": [
                {
                    "properties": {ND_KEY: {"type": "integer", "minimum": 0}, "dtype": dtype, "shape": shape},
                    "required": [ND_KEY, "dtype", "shape"],
                    "not": {"required": [DATA_KEY]},
                },
                # msgpack bin has no JSON type: "contentMediaType" says what the value holds.
                {
                    "properties": {
                        DATA_KEY: {"contentMediaType": "application/octet-stream"},
                        "dtype": dtype,
                        "shape": shape,
                    },
                    "required": [DATA_KEY, "dtype", "shape"],
                    "not": {"required": [ND_KEY]},
                },
            ],
        }

    def example(self):
        return np.zeros([1 if n is None else n for n in self.shape], dtype=self.dtype)


SMALL_ARRAY = 512  # elements; see _sum and fastpath.py's screen of small arrays
_UINT = {4: np.uint32, 8: np.uint64}


def _top_byte(dtype: np.dtype) -> int | None:
    """Offset in an element of the byte with its sign and top exponent bits (None: not a plain
    float of a known byte order)."""
    if dtype.char not in "fd":
        return None
    little = dtype.byteorder == "<" or (dtype.byteorder == "=" and sys.byteorder == "little")
    return dtype.itemsize - 1 if little else 0


def _bits_limit(dtype: np.dtype, lo: float | None, hi: float | None):
    """hi's bit pattern as an unsigned integer, where bounds [0, hi] can be checked on bits."""
    if dtype.kind != "f" or not dtype.isnative or dtype.itemsize not in _UINT or lo != 0.0 or hi is None or hi < 0:
        return None
    return np.array(hi, dtype).view(_UINT[dtype.itemsize])[()]


def _sum(arr: np.ndarray, buf: memoryview) -> float:
    """The sum of a small float array whose bytes are `buf`.

    Numpy's reduction machinery costs about 20 µs when its code is cold (a node woken by one
    small message), where Python's own sum over a few hundred floats costs a few µs either way.
    """
    if arr.dtype.isnative and arr.dtype.char in "fd":
        return sum(buf.cast("B").cast(arr.dtype.char))
    with np.errstate(over="ignore", invalid="ignore"):  # an inf or NaN sum is the answer, not a fault
        return float(np.add.reduce(arr, axis=None))


@dataclass(frozen=True)
class Optional(Spec):
    """None or a value of ``inner``."""

    inner: Spec

    def encode(self, value, frames):
        return None if value is None else self.inner.encode(value, frames)

    def decode(self, value, frames, path):
        return None if value is None else self.inner.decode(value, frames, path)

    def schema(self):
        return {"anyOf": [{"type": "null"}, self.inner.schema()]}

    def example(self):
        return None


@dataclass(frozen=True)
class ListOf(Spec):
    inner: Spec
    max_items: int = 1_000_000

    def encode(self, value, frames):
        return [self.inner.encode(v, frames) for v in value]

    def decode(self, value, frames, path):
        if not isinstance(value, (list, tuple)):
            _fail(path, f"expected a list, got {type(value).__name__}")
        if len(value) > self.max_items:
            _fail(path, f"{len(value)} items, at most {self.max_items}")
        return [self.inner.decode(v, frames, f"{path}[{i}]") for i, v in enumerate(value)]

    def schema(self):
        return {"type": "array", "items": self.inner.schema()}

    def example(self):
        return [self.inner.example()]


@dataclass(frozen=True)
class Plain(Spec):
    """A free-form tree of plain values (maps with string keys, lists, numbers, strings, bools).

    Used where another module owns the validation (the scene, checked by launch.scene).
    """

    kind: type = dict

    def decode(self, value, frames, path):
        if not isinstance(value, self.kind):
            _fail(path, f"expected a {self.kind.__name__}, got {type(value).__name__}")
        _check_plain(value, path)
        return value

    def schema(self):
        return {"type": "object" if self.kind is dict else "array"}

    def example(self):
        return self.kind()


def _check_plain(value, path, depth=0):
    if depth > 32:
        _fail(path, "nested too deep")
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                _fail(path, "map keys must be strings")
            _check_plain(v, f"{path}.{k}", depth + 1)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(v, f"{path}[{i}]", depth + 1)
    elif isinstance(value, float) and not math.isfinite(value):
        _fail(path, "not finite")
    elif value is not None and not isinstance(value, (str, int, float, bool)):
        _fail(path, f"unsupported value of type {type(value).__name__}")
