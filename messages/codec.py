"""The wire codec: a message to ZeroMQ frames and back. The only module that imports msgpack
(fastpath.py decodes the same payloads with msgspec, in front of the reference decoder here).

Frames of one message (messages/README.md has the full description):

0. topic, UTF-8, followed by one NUL byte (so SUB prefix filtering can match a whole name);
1. envelope: msgpack array ``[type, version, publisher, seq, t_pub_ns, flags]``;
2. payload: msgpack map of the message's fields (the header included);
3. and on: one raw C-ordered buffer per array field, referenced from the payload.

Tools that only count or time messages (`topic hz`, `topic bw`, the recorder) read frames 0-1
and never decode the payload.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import msgpack

from . import fastpath
from .base import Message, lookup
from .fields import DecodeError

TOPIC_END = b"\x00"
FLAG_LATCHED = 1
MAX_TOPIC = 256
# What msgpack raises on bytes that are not msgpack (or not of the allowed kinds).
_MALFORMED = (ValueError, TypeError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError)


class Envelope(NamedTuple):
    """What every message carries besides its fields."""

    topic: str
    type: str
    version: int
    publisher: str
    seq: int
    t_pub: int
    flags: int

    @property
    def latched(self) -> bool:
        return bool(self.flags & FLAG_LATCHED)


def topic_frame(topic: str) -> bytes:
    """Frame 0 for a topic: the exact-match subscription prefix."""
    return topic.encode() + TOPIC_END


def encode(topic: str, msg: Message, publisher: str, seq: int, t_pub: int, flags: int = 0) -> list:
    """Frames for one message. An array field over INLINE_BYTES goes out as its own buffer (not
    copied here); a smaller one is in the payload (messages/README.md)."""
    return encode_with_head(topic_frame(topic), msg, publisher, seq, t_pub, flags)


def encode_with_head(head: bytes, msg: Message, publisher: str, seq: int, t_pub: int, flags: int = 0) -> list:
    """`encode` with frame 0 made already (`topic_frame`): a publisher makes its topic's once."""
    buffers: list = []
    payload = _pack(msg.to_wire(buffers))
    return [head, _pack([msg.TYPE, msg.VERSION, publisher, seq, t_pub, flags]), payload, *buffers]


# msgspec's encoder writes the same bytes as msgpack.packb for these plain values (tested) in
# half the time when cold: packb builds a Packer per call.
_pack = fastpath.ENCODER.encode


# Exact types (a bool is not a seq): msgpack only ever makes these.
_ENVELOPE_TYPES = [str, int, str, int, int, int]


def topic_of(head: bytes) -> str | None:
    """The topic name in frame 0, or None if it is not a valid topic frame."""
    try:
        return _topic(head)
    except DecodeError:
        return None


def _topic(head) -> str:
    if type(head) is not bytes:
        head = bytes(head)
    if head[-1:] != TOPIC_END or len(head) > MAX_TOPIC:
        raise DecodeError("topic", "frame 0 is not a NUL-terminated topic name")
    try:
        return head[:-1].decode()
    except UnicodeDecodeError:
        raise DecodeError("topic", "frame 0 is not UTF-8") from None


def parse_envelope(frames: Sequence, topic: str | None = None) -> Envelope:
    """Frames 0-1 of a message, checked; raises DecodeError on anything malformed.

    ``topic``: frame 0's name, where the caller has it from `topic_of` for the same bytes.
    """
    if len(frames) < 3:
        raise DecodeError("", f"{len(frames)} frames, a message has at least 3")
    if topic is None:
        topic = _topic(frames[0])
    try:
        return _new_envelope(Envelope, (topic, *_decode_envelope(frames[1])))
    except fastpath.REFUSED:
        pass  # the checks below give the reason
    try:
        fields = msgpack.unpackb(frames[1])  # str for str (raw=False is msgpack's default)
    except _MALFORMED as exc:
        raise DecodeError("envelope", f"not a msgpack envelope ({exc.__class__.__name__})") from None
    if type(fields) is not list or list(map(type, fields)) != _ENVELOPE_TYPES:
        raise DecodeError("envelope", "expected [type, version, publisher, seq, t_pub, flags]")
    fields.insert(0, topic)
    return _new_envelope(Envelope, fields)  # NamedTuple's own __new__ is a Python function


_new_envelope = tuple.__new__
_decode_envelope = fastpath.ENVELOPE.decode


def decode_payload(
    envelope: Envelope, frames: Sequence, expected: type[Message] | None = None, known: dict | None = None
) -> Message:
    """The message in frames 2.., validated against its type (or `expected`, which must match).

    ``known``: a dict the caller keeps for the types it has decoded before (a subscription's),
    so that a message of one of them skips the registry lookup and its checks: three Python
    calls, 2-3 µs each in a node woken for one message.
    """
    entry = known.get(envelope.type) if known is not None else None
    if entry is None:
        entry = _decoding(envelope.type, expected)
        if known is not None:
            known[envelope.type] = entry  # registered types only (_decoding raises on others)
    cls, fast = entry
    if envelope.version > cls.VERSION:
        raise DecodeError("version", f"{cls.TYPE} v{envelope.version} is newer than this reader's v{cls.VERSION}")
    if fast is not None:
        try:
            return fast(frames[2], frames[3:])
        except fastpath.REFUSED:
            pass  # the reference decoder below accepts it or gives the reason
    try:
        value = msgpack.unpackb(frames[2])
    except _MALFORMED as exc:
        raise DecodeError("payload", f"not msgpack ({exc.__class__.__name__})") from None
    return cls.from_wire(value, frames[3:])


def decode(frames: Sequence, expected: type[Message] | None = None) -> tuple[Envelope, Message]:
    """Envelope and message from frames; raises DecodeError with the field and the reason."""
    envelope = parse_envelope(frames)
    return envelope, decode_payload(envelope, frames, expected)


def _decoding(type_name: str, expected: type[Message] | None) -> tuple[type[Message], Callable | None]:
    """The class a type name decodes to (`expected`, which it must name) and its compiled decoder."""
    cls = expected or _lookup(type_name)
    if type_name != cls.TYPE:
        raise DecodeError("type", f"{type_name} on a {cls.TYPE} subscription")
    return cls, fastpath.decoder(cls)


def _lookup(type_name: str) -> type[Message]:
    try:
        return lookup(type_name)
    except KeyError as exc:
        raise DecodeError("type", str(exc.args[0])) from None


def pack(value) -> bytes:
    """msgpack for control traffic (registry, heartbeats): plain values only."""
    return msgpack.packb(value, use_bin_type=True)


def unpack(data: bytes):
    """Inverse of :func:`pack`; raises DecodeError on malformed input."""
    try:
        return msgpack.unpackb(data, raw=False)
    except _MALFORMED as exc:
        raise DecodeError("", f"not msgpack ({exc.__class__.__name__})") from None
