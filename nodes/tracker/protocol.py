"""ISOTRAK II protocol, pure: host commands as bytes, and an incremental record parser.

Commands follow isotrak2-protocol.md section 2: single letters act at once with no terminator;
commands with parameters end with a carriage return. The parser turns a byte stream into
``Sample`` objects, resynchronising after garbage or a cut record: it only ever skips bytes
that cannot start a valid record, so garbage costs at most the records it touches.
"""

from __future__ import annotations

import math
import re
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from liquidlab.nodes.world.rotation import euler_quat_tuple, matrix_to_euler, quat_to_matrix

from .records import Layout, RecordFormatError, decode_record

# Single-letter commands (High confidence rows of the command table).
RESET = b"\x19"  # Ctrl-Y: reinitialise to the power-up configuration (takes seconds)
CONTINUOUS_ON = b"C"
CONTINUOUS_OFF = b"c"
POLL = b"P"  # one record per active station
ASCII_FORMAT = b"F"
BINARY_FORMAT = b"f"
INCHES = b"U"
CENTIMETRES = b"u"
STATUS = b"S"
SUSPEND = b"\x13"  # Ctrl-S
RESUME = b"\x11"  # Ctrl-Q


def _command(letter: bytes, *args: float) -> bytes:
    return letter + b",".join(b"%.6g" % float(a) for a in args) + b"\r"


def output_list(items: tuple[int, ...] | list[int]) -> bytes:
    """``O`` command: one output list for all stations (no station number on the ISOTRAK II)."""
    Layout(tuple(items))  # validates the item numbers
    return _command(b"O", *items)


def units(centimetres: bool) -> bytes:
    """``u`` (centimetres) or ``U`` (inches)."""
    return CENTIMETRES if centimetres else INCHES


def data_format(binary: bool) -> bytes:
    """``f`` (binary) or ``F`` (ASCII)."""
    return BINARY_FORMAT if binary else ASCII_FORMAT


def boresight(station: int) -> bytes:
    """``B``: the current orientation becomes the reference (output angles 0, 0, 0)."""
    return _command(b"B", station)


def unboresight(station: int) -> bytes:
    """``b``: undo ``boresight``."""
    return _command(b"b", station)


def alignment(station: int, origin: tuple, x_point: tuple, y_point: tuple) -> bytes:
    """``A``: alignment frame from three measured points (cm). Incremental: send ``R`` first."""
    return _command(b"A", station, *origin, *x_point, *y_point)


def reset_alignment(station: int) -> bytes:
    """``R``: alignment back to the transmitter frame."""
    return _command(b"R", station)


def hemisphere(station: int, direction: tuple) -> bytes:
    """``H``: a vector pointing into the hemisphere of operation."""
    return _command(b"H", station, *direction)


def position_filter(f: float, flow: float, fhigh: float, factor: float) -> bytes:
    """``x``: position filter (the manual's starting point is 0.2, 0.2, 0.8, 0.8)."""
    return _command(b"x", f, flow, fhigh, factor)


def attitude_filter(f: float, flow: float, fhigh: float, factor: float) -> bytes:
    """``v``: attitude filter, same parameters as ``position_filter``."""
    return _command(b"v", f, flow, fhigh, factor)


@dataclass(frozen=True)
class Sample:
    """One station's record.

    Attributes
    ----------
    station : int
        1 or 2.
    position_cm : ndarray, shape (3,)
        Device frame (+X forward, +Y right, +Z down), centimetres.
    euler_deg : ndarray, shape (3,)
        Azimuth, elevation, roll in degrees (from item 4, or from the quaternion of item 11).
    button : int
        1 when the stylus button is pressed (status ``'@'``), else 0.
    t_ns : int
        ``time.monotonic_ns()`` when the record's last byte had arrived.
    quaternion : ndarray, shape (4,), or None
        [w, x, y, z] as sent (item 11), not renormalised; None if not in the list.
    """

    station: int
    position_cm: NDArray[np.float64]
    euler_deg: NDArray[np.float64]
    button: int
    t_ns: int
    quaternion: NDArray[np.float64] | None = None


@dataclass
class Counters:
    """Parser statistics: good records, resynchronisations, discarded bytes, text replies."""

    records: int = 0
    resyncs: int = 0
    bad_bytes: int = 0
    replies: int = 0


_HIGH_BIT = re.compile(rb"[\x80-\xff]")  # a binary record's start marker
_ASCII_START = re.compile(rb"[02]")  # an ASCII record ('0') or a text reply ('2')
_MAX_REPLY = 256  # longest type-2 text reply accepted between records (bytes)
_REPLY_HEAD = re.compile(rb"2[ 12][A-Za-z]")


@dataclass
class Parser:
    """Incremental parser of a record stream.

    Parameters
    ----------
    layout : Layout
        The output list and format configured on the device; it must contain position
        (item 2) and an orientation (item 4 or 11).
    inches : bool, default: False
        The device is in inch mode (ASCII positions are converted to cm).
    consistency_deg : float, default: 0.5
        When the list has both Euler angles (4) and the quaternion (11), the largest angle
        allowed between the turns they describe (quantisation alone gives about 0.02).
        Binary records carry no checksum; this cross-check is what rejects a record that
        garbage has cut into.
    """

    layout: Layout
    inches: bool = False
    consistency_deg: float = 0.5
    counters: Counters = field(default_factory=Counters)
    replies: deque[bytes] = field(default_factory=lambda: deque(maxlen=64))

    def __post_init__(self) -> None:
        items = self.layout.items
        if 2 not in items or not (4 in items or 11 in items):
            raise RecordFormatError(
                f"output list {list(items)}: a sample needs item 2 (position) and item 4 (Euler) or 11 (quaternion)"
            )
        self._buf = bytearray()
        self._synced = True  # so that junk before the first record counts as one resync

    @property
    def pending(self) -> int:
        """Bytes held back, waiting for the rest of a record that may start there."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget buffered bytes (a new connection); the counters keep counting."""
        self._buf.clear()
        self._synced = True

    def feed(self, data: bytes, t_ns: int | None = None) -> list[Sample]:
        """Add received bytes; return the records they complete.

        Parameters
        ----------
        data : bytes
            Bytes as read from the port, any split.
        t_ns : int, optional
            Arrival time of the last byte of ``data`` (default: now, ``time.monotonic_ns``).
        """
        t = time.monotonic_ns() if t_ns is None else t_ns
        self._buf += data
        out: list[Sample] = []
        pos, wait = 0, False
        while not wait and pos < len(self._buf):
            pos, wait = self._step(pos, t, out)
        del self._buf[:pos]
        return out

    def _discard(self, n: int) -> None:
        self.counters.bad_bytes += n
        if self._synced:
            self.counters.resyncs += 1
            self._synced = False

    def _accept(self, record: bytes | bytearray, t: int, out: list[Sample]) -> bool:
        """Append the record's sample to ``out`` if it is a valid, plausible record."""
        decoded = decode_record(self.layout, record, self.inches)
        if decoded is None or not _plausible(decoded[2], self.consistency_deg):
            return False
        station, status, values = decoded
        quat = values.get(11)
        euler = values[4] if 4 in values else matrix_to_euler(quat_to_matrix(values[11]))
        self.counters.records += 1
        self._synced = True
        out.append(Sample(station, values[2], euler, int(status == ord("@")), t, quat))
        return True

    def _step(self, pos: int, t: int, out: list[Sample]) -> tuple[int, bool]:
        """One parsing step at ``pos``: returns (new pos, wait for more bytes).

        Bytes that cannot start a record are discarded up to the next that can; a start that
        holds no valid record costs one byte.
        """
        buf, n = self._buf, self.layout.wire_length
        m = (_HIGH_BIT if self.layout.binary else _ASCII_START).search(buf, pos)
        start = len(buf) if m is None else m.start()
        if start > pos:
            self._discard(start - pos)
            return start, False
        if buf[pos] == 0x32:  # ASCII '2': perhaps a text reply to a command, mixed into the stream
            reply, wait = self._reply_at(pos)
            if reply:
                self.replies.append(reply)
                self.counters.replies += 1
                return pos + len(reply), False
            if wait:
                return pos, True
        else:
            cut = _HIGH_BIT.search(buf, pos + 1, pos + n) if self.layout.binary else None
            if cut is not None:  # a second binary start marker inside the window: this record was cut
                self._discard(cut.start() - pos)
                return cut.start(), False
            if len(buf) - pos < n:
                return pos, True
            if self._accept(buf[pos : pos + n], t, out):
                return pos + n, False
        self._discard(1)
        return pos + 1, False

    def _reply_at(self, pos: int) -> tuple[bytes | None, bool]:
        """A type-2 reply (``2``, station or blank, a letter, text, CR LF) at ``pos``.

        Returns (reply or None, wait for more bytes). A candidate that holds a valid record
        is no reply (garbage that happens to look like a header must not eat records).
        """
        buf, n = self._buf, self.layout.wire_length
        if len(buf) - pos < 3:
            return None, True
        # Real replies come whole, between records; out of sync a '2' is more likely noise.
        if not self._synced or not _REPLY_HEAD.match(buf, pos):
            return None, False
        end = buf.find(b"\n", pos, pos + _MAX_REPLY)
        if end < 0:
            return None, len(buf) - pos < _MAX_REPLY
        reply = bytes(buf[pos : end + 1])
        if (
            not reply.endswith(b"\r\n")
            or not reply.isascii()
            or any(decode_record(self.layout, buf[i : i + n]) for i in range(pos, end) if buf[i] == 0x30)
        ):
            return None, False
        return reply, False


def _plausible(values: dict[int, NDArray[np.float64]], tol_deg: float) -> bool:
    """Range checks, and Euler and quaternion describing the same turn when both are sent."""
    euler, quat = values.get(4), values.get(11)
    if euler is not None:
        az, el, roll = euler.tolist()
        if not (abs(el) <= 90.01 and abs(az) <= 180.01 and abs(roll) <= 180.01):
            return False
    if quat is not None:
        norm = math.sqrt(float(quat @ quat))
        if not 0.5 < norm < 1.5:  # device quaternions may be off unit length, not this far
            return False
        if euler is not None:
            # The angle between the two turns is 2 acos(|q_euler . q|).
            qe = euler_quat_tuple(*euler.tolist())
            cos_half = abs(sum(a * b for a, b in zip(qe, quat.tolist()))) / norm
            return cos_half >= math.cos(math.radians(tol_deg) / 2)
    return True


def parse_status_reply(reply: bytes) -> dict[str, object]:
    """Check an ``S`` reply: it must start with ``'2'`` and be at least 21 bytes.

    The layout beyond that is UNCONFIRMED for the ISOTRAK II; the emulator's (invented) layout
    ``21S`` + 3 hex flag digits (bit 0 binary, bit 1 cm, bit 3 continuous) is decoded when it
    matches, else ``flags`` is None.

    Raises
    ------
    ValueError
        If the reply is not a status record.
    """
    text = reply.rstrip(b"\r\n")
    if len(reply) < 21 or not reply.startswith(b"2") or not text.isascii():
        raise ValueError(f"status reply {reply[:40]!r}: not a status record (needs >= 21 bytes starting with '2')")
    m = re.match(rb"2.S([0-9A-Fa-f]{3})", text)
    flags = int(m.group(1), 16) if m else None
    info: dict[str, object] = {"text": text.decode("ascii"), "flags": flags}
    if flags is not None:
        info.update(binary=bool(flags & 1), centimetres=bool(flags & 2), continuous=bool(flags & 8))
    return info
