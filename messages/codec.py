"""The wire codec: a message to ZeroMQ frames and back, on msgspec.

Frames of one message (messages/README.md has the full description):

0. topic, UTF-8, followed by one NUL byte (so SUB prefix filtering can match a whole name);
1. envelope: msgpack array ``[type, version, publisher, seq, t_pub_ns, flags]``;
2. payload: msgpack map of the message's fields (the header included);
3. and on: one raw C-ordered buffer per array field over INLINE_BYTES, referenced from the payload.

Tools that only count or time messages (`topic hz`, `topic bw`, the recorder) read frames 0-1
and never decode the payload.
"""

from __future__ import annotations

import contextvars
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import msgspec
import numpy as np

from .base import Message, array_hook, decoded, lookup
from .fields import DecodeError, array_to_wire

TOPIC_END = b"\x00"
FLAG_LATCHED = 1
MAX_TOPIC = 256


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


#: The array frames of the message being encoded (enc_hook appends to them).
_ARRAYS: contextvars.ContextVar[list] = contextvars.ContextVar("arrays")


def _encode_extra(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return array_to_wire(value, _ARRAYS.get())
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot encode {type(value).__name__}")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=_encode_extra)
_ENVELOPE = msgspec.msgpack.Decoder(tuple[str, int, str, int, int, int])
_DECODERS: dict[type, Callable[[bytes], Message]] = {}


def topic_frame(topic: str) -> bytes:
    """Frame 0 for a topic: the exact-match subscription prefix."""
    return topic.encode() + TOPIC_END


def encode(topic: str, msg: Message, publisher: str, seq: int, t_pub: int, flags: int = 0) -> list:
    """Frames for one message. An array field over INLINE_BYTES goes out as its own buffer (not
    copied here); a smaller one is in the payload (messages/README.md)."""
    return encode_with_head(topic_frame(topic), msg, publisher, seq, t_pub, flags)


def encode_with_head(head: bytes, msg: Message, publisher: str, seq: int, t_pub: int, flags: int = 0) -> list:
    """`encode` with frame 0 made already (`topic_frame`): a publisher makes its topic's once."""
    arrays: list = []
    token = _ARRAYS.set(arrays)
    try:
        payload = _ENCODER.encode(msg)
    finally:
        _ARRAYS.reset(token)
    return [head, _ENCODER.encode((msg.TYPE, msg.VERSION, publisher, seq, t_pub, flags)), payload, *arrays]


def topic_of(head: bytes) -> str | None:
    """The topic name in frame 0, or None if it is not a valid topic frame."""
    try:
        return _topic(head)
    except DecodeError:
        return None


def _topic(head) -> str:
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
        return Envelope(topic, *_ENVELOPE.decode(frames[1]))
    except msgspec.ValidationError:
        raise DecodeError("envelope", "expected [type, version, publisher, seq, t_pub, flags]") from None
    except msgspec.DecodeError as exc:
        raise DecodeError("envelope", f"not a msgpack envelope ({exc})") from None


def decode_payload(envelope: Envelope, frames: Sequence, expected: type[Message] | None = None) -> Message:
    """The message in frames 2.., checked against its type (or `expected`, which it must name)."""
    cls = expected or _lookup(envelope.type)
    if envelope.type != cls.TYPE:
        raise DecodeError("type", f"{envelope.type} on a {cls.TYPE} subscription")
    if envelope.version > cls.VERSION:
        raise DecodeError("version", f"{cls.TYPE} v{envelope.version} is newer than this reader's v{cls.VERSION}")
    decode = _DECODERS.get(cls)
    if decode is None:
        decode = _DECODERS[cls] = msgspec.msgpack.Decoder(cls, dec_hook=array_hook).decode
    try:
        return decoded(decode, frames[2], list(frames[3:]))
    except msgspec.DecodeError as exc:
        raise DecodeError("payload", f"not msgpack ({exc})") from None


def decode(frames: Sequence, expected: type[Message] | None = None) -> tuple[Envelope, Message]:
    """Envelope and message from frames; raises DecodeError with the field and the reason."""
    envelope = parse_envelope(frames)
    return envelope, decode_payload(envelope, frames, expected)


def _lookup(type_name: str) -> type[Message]:
    try:
        return lookup(type_name)
    except KeyError as exc:
        raise DecodeError("type", str(exc.args[0])) from None


def pack(value) -> bytes:
    """msgpack for control traffic (registry, heartbeats): plain values only."""
    return _ENCODER.encode(value)


def unpack(data: bytes):
    """Inverse of :func:`pack`; raises DecodeError on malformed input."""
    try:
        return msgspec.msgpack.decode(data)
    except msgspec.DecodeError as exc:
        raise DecodeError("", f"not msgpack ({exc})") from None
