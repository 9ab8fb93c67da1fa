"""The field checks msgspec cannot express, in one place, and the two wire forms of an array.

msgspec checks in C what a type annotation says: kinds, required fields, integer and float
bounds (`Meta`), string choices (`Literal`), nesting. What it cannot say is here: finite floats,
short vectors (length, finite, bounded, unit quaternions normalised), numpy arrays (dtype,
shape, byte count, finite or bounded values) and free-form trees. A record runs these on its
fields once, when it is decoded (`base.Struct.__post_init__`); every failure raises
:class:`DecodeError` naming the field path and the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Key that marks an array stored in an out-of-band frame (see messages/README.md).
ND_KEY = "__nd__"
#: Key of an array's bytes carried in the payload itself, as msgpack bin.
DATA_KEY = "data"
#: Arrays of at most this many bytes travel in the payload: each frame of a multipart message
#: costs every hop (sender, hub, capture, receiver) a few microseconds, and copying a few KB
#: costs less. Larger ones keep their own zero-copy frame.
INLINE_BYTES = 4096
_NUMBERS = (int, float)
SMALL_ARRAY = 512  # elements (_all_finite)


class DecodeError(ValueError):
    """A message from the wire that cannot be accepted, with the field path and the reason."""

    def __init__(self, path: str, reason: str):
        super().__init__(f"{path}: {reason}" if path else reason)
        self.path = path
        self.reason = reason

    def within(self, parent: str) -> DecodeError:
        """The same error seen from the record that holds the field `parent`."""
        if not parent:
            return self
        joined = parent + ("" if not self.path or self.path.startswith("[") else ".") + self.path
        return DecodeError(joined, self.reason)


def finite(value: float, plain: bool = False) -> float:
    if not math.isfinite(value):
        raise DecodeError("", f"not finite ({value})")
    return value


@dataclass(frozen=True)
class Vec:
    """A short float vector, a msgpack array on the wire, a float64 array (n,) in a record.

    ``unit``: a quaternion-like unit vector, its norm within ``unit_tol`` of 1, normalised on
    decode. ``lo``/``hi`` bound every component (colours in [0, 1]).
    """

    n: int
    unit: bool = False
    unit_tol: float = 1e-3
    lo: float | None = None
    hi: float | None = None

    def check(self, value: np.ndarray, plain: bool = False) -> np.ndarray:
        if value.shape != (self.n,):
            raise DecodeError("", f"expected a list of {self.n} numbers")
        values = value.tolist()  # a few floats: plain Python is cheaper than numpy's ufuncs
        if not all(map(math.isfinite, values)):
            raise DecodeError("", "not finite")
        if (self.lo is not None and min(values) < self.lo) or (self.hi is not None and max(values) > self.hi):
            raise DecodeError("", f"component outside [{self.lo}, {self.hi}]")
        if self.unit:
            norm = math.hypot(*values)  # no overflow, however large the components
            if abs(norm - 1.0) > self.unit_tol:
                raise DecodeError("", f"not a unit quaternion (norm {norm:.6g})")
            value = value / norm
        return value

    def schema(self) -> dict:
        item: dict = {"type": "number"} | _bounds(self.lo, self.hi)
        return {"type": "array", "items": item, "minItems": self.n, "maxItems": self.n}

    def example(self) -> list[float]:
        if self.unit:
            return [1.0] + [0.0] * (self.n - 1)
        return [0.0 if self.lo is None else float(self.lo)] * self.n


@dataclass(frozen=True)
class Array:
    """A numpy array of two or more axes: in the payload when small, else its own frame.

    ``shape`` has one entry per axis: an int fixes the axis length, None lets it vary. The
    payload holds ``{"dtype": str, "shape": [...], "data": bin}`` for an array of at most
    INLINE_BYTES, else ``{"__nd__": i, "dtype": str, "shape": [...]}`` with the bytes in frame
    ``3 + i``; C order either way, and a reader takes both (messages/README.md).
    """

    shape: tuple[int | None, ...]
    dtype: str
    finite: bool = True
    lo: float | None = None
    hi: float | None = None
    _dtype: np.dtype = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.shape) < 2:  # one axis is a Vec: the encoder tells them apart by rank
            raise ValueError("an Array field has at least two axes")
        object.__setattr__(self, "_dtype", np.dtype(self.dtype))  # np.dtype() costs a microsecond

    def check(self, value: np.ndarray, plain: bool = False) -> np.ndarray:
        if plain:  # JSON's nested lists: cast to the field's dtype
            value = _cast(value, self.dtype)
        if value.ndim != len(self.shape) or any(w is not None and w != n for w, n in zip(self.shape, value.shape)):
            raise DecodeError("", f"shape {value.shape} where {self._shape_text()} is required")
        if value.dtype != self._dtype:
            raise DecodeError("", f"dtype {value.dtype} where {self._dtype} is required")
        if not value.size or value.dtype.kind not in "fiu":
            return value
        if self.lo is None and self.hi is None:
            if self.finite and value.dtype.kind == "f" and not _all_finite(value):
                raise DecodeError("", "not finite")
            return value
        low, high = value.min(), value.max()  # NaN if any element is, inf if any is
        if self.finite and value.dtype.kind == "f" and not (np.isfinite(low) and np.isfinite(high)):
            raise DecodeError("", "not finite")
        if (self.lo is not None and not low >= self.lo) or (self.hi is not None and not high <= self.hi):
            raise DecodeError("", f"values outside [{self.lo}, {self.hi}]")
        return value

    def _shape_text(self) -> str:
        return "(" + ", ".join("N" if n is None else str(n) for n in self.shape) + ")"

    def schema(self) -> dict:
        dtype = {"const": np.dtype(self.dtype).str}
        n = len(self.shape)
        shape = {"type": "array", "items": {"type": "integer"}, "minItems": n, "maxItems": n}
        # msgpack bin has no JSON type: "contentMediaType" says what the value holds.
        forms = [
            (ND_KEY, {"type": "integer", "minimum": 0}),
            (DATA_KEY, {"contentMediaType": "application/octet-stream"}),
        ]
        return {
            "type": "object",
            "description": f"numpy array {self._shape_text()} {dtype['const']}: its bytes as msgpack bin "
            f"in {DATA_KEY!r}, or in frame 3 + {ND_KEY} (messages/README.md)",
            "oneOf": [
                {
                    "properties": {key: form, "dtype": dtype, "shape": shape},
                    "required": [key, "dtype", "shape"],
                    "not": {"required": [other]},
                }
                for (key, form), (other, _) in zip(forms, forms[::-1])
            ],
        }

    def example(self) -> np.ndarray:
        return np.zeros([1 if n is None else n for n in self.shape], dtype=self._dtype)


def _all_finite(value: np.ndarray) -> bool:
    """Whether every element of a float array is finite. A small one is summed in Python: numpy's
    ufuncs cost tens of µs when their code is cold (a node woken for one message), Python's sum
    over a few hundred floats a few µs; only a sum that is not finite needs the exact test."""
    if value.size <= SMALL_ARRAY and math.isfinite(sum(value.ravel().tolist())):
        return True
    return bool(np.isfinite(value).all())


def _bounds(lo: float | None, hi: float | None) -> dict:
    return ({} if lo is None else {"minimum": lo}) | ({} if hi is None else {"maximum": hi})


def _cast(value: np.ndarray, dtype: str) -> np.ndarray:
    if value.dtype.kind not in "biuf":
        raise DecodeError("", f"expected numbers, got {value.dtype}")
    return np.ascontiguousarray(value, dtype=dtype)


def array_from_wire(value: Any, frames: list, plain: bool = False) -> np.ndarray:
    """What an array or vector field's wire value holds, before its spec's check: a list of
    numbers (a vector; from JSON, nested lists) or a reference to bytes (an array).

    ``frames``: the message's array frames (3 and on). The array is a view of its bytes.
    """
    if isinstance(value, list):
        if plain:
            try:
                return _cast(np.array(value), "float64")
            except ValueError:
                raise DecodeError("", "expected nested lists of numbers") from None
        if not all(type(x) in _NUMBERS for x in value):  # exact types: a bool is no number here
            raise DecodeError("", "expected a list of numbers")
        return np.array(value, dtype=np.float64)
    if not isinstance(value, dict) or (ND_KEY in value) == (DATA_KEY in value):
        raise DecodeError("", f"expected an array: {ND_KEY!r} (a frame) or {DATA_KEY!r} (its bytes), one of them")
    if DATA_KEY in value:
        if not isinstance(value[DATA_KEY], bytes):
            raise DecodeError("", f"array {DATA_KEY!r} must be msgpack bin")
        buf = memoryview(value[DATA_KEY])
    else:
        index = value[ND_KEY]
        if type(index) is not int or not 0 <= index < len(frames):
            raise DecodeError("", "array frame missing")
        buf = memoryview(frames[index])
    shape, dtype = value.get("shape"), _dtype(value.get("dtype"))
    if not isinstance(shape, list) or len(shape) < 2 or not all(type(n) is int and n >= 0 for n in shape):
        raise DecodeError("", f"bad array shape {shape!r}")
    if buf.nbytes != dtype.itemsize * math.prod(shape):
        raise DecodeError(
            "", f"array holds {buf.nbytes} bytes, shape {tuple(shape)} needs {dtype.itemsize * math.prod(shape)}"
        )
    return np.ndarray(tuple(shape), dtype, buf)


def _dtype(name: Any) -> np.dtype:
    if not isinstance(name, str):  # numpy reads lists and dicts as record dtypes
        raise DecodeError("", f"bad dtype {name!r}")
    try:
        dtype = np.dtype(name)
    except (TypeError, ValueError, SyntaxError):
        raise DecodeError("", f"bad dtype {name!r}") from None
    if dtype.kind not in "biuf":
        raise DecodeError("", f"bad dtype {name!r}")
    return dtype


def array_to_wire(array: np.ndarray, frames: list) -> Any:
    """The wire value of an array field (two or more axes: an Array) or a vector (one axis)."""
    if array.ndim == 1:
        return array.tolist()  # Python floats, a msgpack array
    array = np.ascontiguousarray(array)
    if array.nbytes <= INLINE_BYTES:
        return {"dtype": array.dtype.str, "shape": list(array.shape), DATA_KEY: array.data}
    frames.append(array)
    return {ND_KEY: len(frames) - 1, "dtype": array.dtype.str, "shape": list(array.shape)}


def plain_tree(value: Any, plain: bool = False, depth: int = 0) -> Any:
    """A free-form tree of plain values (maps with string keys, lists, finite numbers, strings,
    bools, None), where another module owns the validation (the scene: nodes' scene spec)."""
    if depth > 32:
        raise DecodeError("", "nested too deep")
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise DecodeError("", "map keys must be strings")
            _within(plain_tree, v, k, depth)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _within(plain_tree, v, f"[{i}]", depth)
    elif isinstance(value, float):
        finite(value)
    elif value is not None and not isinstance(value, (str, int, bool)):
        raise DecodeError("", f"unsupported value of type {type(value).__name__}")
    return value


def _within(check, value, name: str, depth: int) -> None:
    try:
        check(value, False, depth + 1)
    except DecodeError as exc:
        raise exc.within(name) from None
