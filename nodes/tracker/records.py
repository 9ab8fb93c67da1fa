"""ISOTRAK II data records: output-list layouts, ASCII fields and the 3SPACE binary packing.

One record (isotrak2-protocol.md, sections 3 and 4) is a header of three bytes (``'0'``, the
station digit, a status byte) followed by the items of the ``O`` output list. ASCII items are
fixed 7-character columns; binary items are little-endian int16 counts, and the raw record is
sent in groups of 7 bytes each followed by a byte of their high bits, with bit 7 of the first
byte set as the start marker.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

CM_PER_INCH = 2.54
#: Binary position full scale: 32768 counts = 65.48 in = 166.32 cm, in either unit mode.
BINARY_CM_PER_COUNT = 166.32 / 32768
#: Binary quaternion and direction-cosine scale: 32767 counts = 1.0.
BINARY_UNIT_PER_COUNT = 1.0 / 32767
#: Binary Euler full scale, UNCONFIRMED (by analogy: 32768 counts = 180 degrees).
BINARY_EULER_FULL_SCALE_DEG = 180.0

STATUS_BYTES = b" *@"  # plain receiver, stylus released, stylus pressed (High/Medium)
#: FASTRAK puts BIT error letters in the status byte; whether the ISOTRAK II does is UNCONFIRMED.
STATUS_LETTERS = bytes(range(ord("A"), ord("Z") + 1))

# Item number -> (name, number of values, kind); kind picks the ASCII format and binary scale.
ITEMS: dict[int, tuple[str, int, str]] = {
    0: ("space", 0, "sep"),
    1: ("crlf", 0, "sep"),
    2: ("position", 3, "length"),
    3: ("relative", 3, "length"),
    4: ("euler", 3, "angle"),
    5: ("x_cosines", 3, "unit"),
    6: ("y_cosines", 3, "unit"),
    7: ("z_cosines", 3, "unit"),
    11: ("quaternion", 4, "unit"),
}
_SEPARATOR = {0: b" ", 1: b"\r\n"}
_TWO_PLACES, _FOUR_PLACES = re.compile(rb" *-?\d{1,4}\.\d\d"), re.compile(rb" *-?\d\.\d{4}")
# Kind -> ASCII format and the 7-byte fields it prints.
_ASCII = {"length": (b"%7.2f", _TWO_PLACES), "angle": (b"%7.2f", _TWO_PLACES), "unit": (b"%7.4f", _FOUR_PLACES)}


class RecordFormatError(ValueError):
    """An output list or record that the ISOTRAK II format cannot express."""


@dataclass(frozen=True)
class Layout:
    """The byte layout of a data record for one output list and format.

    Parameters
    ----------
    items : tuple of int
        The ``O`` list, e.g. ``(2, 4, 1)``.
    binary : bool
        True for the packed binary format (``f``), False for ASCII (``F``).
    euler_full_scale_deg : float, default: 180
        Binary Euler angle at 32768 counts (UNCONFIRMED).
    status_letters : bool, default: False
        Accept status bytes ``A``-``Z`` (FASTRAK-style BIT warnings, UNCONFIRMED on the
        ISOTRAK II) besides space, ``*`` and ``@``. Off, they make a record invalid, which
        keeps resynchronisation strict.
    """

    items: tuple[int, ...] = (2, 4, 1)
    binary: bool = False
    euler_full_scale_deg: float = BINARY_EULER_FULL_SCALE_DEG
    status_letters: bool = False

    def __post_init__(self) -> None:
        bad = [i for i in self.items if i not in ITEMS]
        if bad:
            raise RecordFormatError(f"output list {list(self.items)}: unknown item(s) {bad}")
        if not self.items:
            raise RecordFormatError("output list is empty")
        if not self.euler_full_scale_deg > 0:
            raise RecordFormatError(f"euler_full_scale_deg: {self.euler_full_scale_deg} is not > 0")

    @cached_property
    def status_bytes(self) -> bytes:
        """Status byte values a valid record may carry."""
        return STATUS_BYTES + (STATUS_LETTERS if self.status_letters else b"")

    @cached_property
    def binary_scale(self) -> dict[str, float]:
        """Physical units per binary count, per kind of item."""
        return {
            "length": BINARY_CM_PER_COUNT,
            "angle": self.euler_full_scale_deg / 32768,
            "unit": BINARY_UNIT_PER_COUNT,
        }

    @cached_property
    def raw_length(self) -> int:
        """Bytes of the unpacked record: header plus items."""
        per_value = 2 if self.binary else 7
        return 3 + sum(ITEMS[i][1] * per_value + len(_SEPARATOR.get(i, b"")) for i in self.items)

    @cached_property
    def wire_length(self) -> int:
        """Bytes on the wire: ASCII is sent as is; binary adds one high-bits byte per 7."""
        n = self.raw_length
        return n + (n + 6) // 7 if self.binary else n


def encode_record(
    layout: Layout, station: int, status: bytes, values: dict[int, ArrayLike], inches: bool = False
) -> bytes:
    """Encode one data record as the device sends it.

    Parameters
    ----------
    layout : Layout
    station : int
        1 or 2.
    status : bytes
        One byte of ``layout.status_bytes``.
    values : dict of int to array_like
        Values per item: lengths in cm, angles in degrees, unit quantities dimensionless.
    inches : bool, default: False
        ASCII lengths in inches (``U``); binary lengths use the same scale in both modes.

    Returns
    -------
    bytes
        ``layout.wire_length`` bytes.

    Raises
    ------
    RecordFormatError
        For a non-finite value in binary (ASCII prints it, as ``%7.2f`` does: ``    nan``).
    """
    parts = [b"0", b"%d" % station, status]
    for item in layout.items:
        _, count, kind = ITEMS[item]
        if kind == "sep":
            parts.append(_SEPARATOR[item])
            continue
        v = np.asarray(values[item], dtype=float).reshape(count)
        if kind == "length" and inches and not layout.binary:
            v = v / CM_PER_INCH
        if layout.binary:
            if not np.all(np.isfinite(v)):
                raise RecordFormatError(f"item {item}: binary counts cannot carry {v}")
            counts = np.rint(v / layout.binary_scale[kind]).astype(np.int64)
            # Angles wrap (180 deg is -180 deg); other quantities saturate at the int16 ends.
            if kind == "angle":
                counts = (counts + 32768) % 65536 - 32768
            else:
                counts = np.clip(counts, -32768, 32767)
            parts.append(struct.pack(f"<{count}h", *counts.tolist()))
        else:
            # + 0.0 turns -0.0 into 0.0; a tiny negative still prints "-0.00", as C does.
            parts.extend(_ASCII[kind][0] % (x + 0.0) for x in v.tolist())
    raw = b"".join(parts)
    return pack7(raw) if layout.binary else raw


def decode_record(
    layout: Layout, record: bytes | bytearray | memoryview, inches: bool = False
) -> tuple[int, int, dict[int, NDArray[np.float64]]] | None:
    """Decode one complete record, or None if it is not a valid record of this layout.

    Parameters
    ----------
    layout : Layout
    record : bytes
        Exactly ``layout.wire_length`` bytes (binary: still packed).
    inches : bool, default: False
        The device is in inch mode: ASCII lengths are converted to cm.

    Returns
    -------
    (station, status, values) or None
        ``status`` is the status byte's value; ``values`` maps items to arrays in cm, degrees or
        dimensionless units.
    """
    raw = unpack7(record) if layout.binary else bytes(record)
    if (
        raw is None
        or len(raw) != layout.raw_length
        or raw[0] != 0x30
        or raw[1] not in b"12"
        or raw[2] not in layout.status_bytes
    ):
        return None
    values: dict[int, NDArray[np.float64]] = {}
    pos = 3
    for item in layout.items:
        _, count, kind = ITEMS[item]
        if kind == "sep":
            sep = _SEPARATOR[item]
            if raw[pos : pos + len(sep)] != sep:
                return None
            pos += len(sep)
        elif layout.binary:
            counts = struct.unpack_from(f"<{count}h", raw, pos)
            values[item] = np.array(counts, dtype=float) * layout.binary_scale[kind]
            pos += 2 * count
        else:
            fields = [raw[pos + 7 * k : pos + 7 * k + 7] for k in range(count)]
            if not all(_ASCII[kind][1].fullmatch(f) for f in fields):
                return None
            v = np.array([float(f) for f in fields])
            values[item] = v * CM_PER_INCH if kind == "length" and inches else v
            pos += 7 * count
    return raw[1] - 0x30, raw[2], values


def pack7(raw: bytes) -> bytes:
    """Pack a raw record: each group of 7 bytes loses bit 7, which goes into a trailing byte.

    Bit j of the trailing byte is bit 7 of the group's j-th byte; bit 7 of the first
    transmitted byte is then set as the start-of-record marker.
    """
    out = bytearray()
    for g in range(0, len(raw), 7):
        group = raw[g : g + 7]
        out.extend(b & 0x7F for b in group)
        out.append(sum(((b >> 7) & 1) << j for j, b in enumerate(group)))
    out[0] |= 0x80
    return bytes(out)


def unpack7(wire: bytes | bytearray | memoryview) -> bytes | None:
    """Undo ``pack7``; None if the bytes cannot be a packed record.

    That is: no start marker, bit 7 set on any other byte, or a high-bits byte with bits for
    bytes its group does not have (binary records have no checksum, so every structural
    check helps to reject a record that garbage has cut into).
    """
    if not wire or not wire[0] & 0x80 or any(b & 0x80 for b in wire[1:]):
        return None
    out = bytearray()
    for g in range(0, len(wire), 8):
        chunk = wire[g : g + 8]
        data, high = chunk[:-1], chunk[-1]
        if high >> len(data):  # high bits for bytes that a short last group does not have
            return None
        out.extend(b | (((high >> j) & 1) << 7) for j, b in enumerate(data))
    out[0] &= 0x7F  # the marker, not data: raw byte 0 is '0' (0x30)
    return bytes(out)
