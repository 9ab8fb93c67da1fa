"""The recording format: MCAP with msgpack messages that hold the exact wire frames.

One MCAP message = ``msgpack.packb([frame0, frame1, frame2, ...])``, an array of ``bin``
values: frame 0 the topic plus NUL, frame 1 the envelope, frame 2 the payload, then the array
buffers (messages/README.md). ``log_time`` is when the capture socket received it (ns since the
epoch), ``publish_time`` the envelope's ``t_pub``, ``sequence`` its ``seq`` mod 2**32. One channel
per topic and type, with a JSON Schema of the type (schema name = type name).
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import msgpack

MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
#: Metadata record names written by liquidlab (all values are strings, as MCAP requires).
VERSIONS = "liquidlab.versions"
RECORDING = "liquidlab.recording"
TOPICS = "liquidlab.topics"
DROPS = "liquidlab.drops"
SEQ_MASK = 0xFFFFFFFF


class FormatError(ValueError):
    """An MCAP message whose data is not a list of frames."""


def pack_frames(frames: Sequence) -> bytes:
    """MCAP message data for one wire message: a msgpack array of its frames as bin values."""
    return msgpack.packb([bytes(f) for f in frames], use_bin_type=True)


def unpack_frames(data: bytes) -> list[bytes]:
    """The wire frames of one MCAP message; FormatError if it is not an array of >= 3 bin values."""
    try:
        frames = msgpack.unpackb(data, raw=False)
    except (ValueError, TypeError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as exc:
        raise FormatError(f"message data is not msgpack ({exc.__class__.__name__})") from None
    if not isinstance(frames, list) or len(frames) < 3 or not all(isinstance(f, bytes) for f in frames):
        raise FormatError("message data is not an array of >= 3 frames (bin)")
    return frames


def schema_data(type_name: str) -> bytes:
    """The JSON Schema of a message type, as stored in the file (a stub for an unknown type)."""
    from liquidlab.messages.base import lookup

    try:
        schema = lookup(type_name).json_schema()
    except KeyError:
        schema = {"title": type_name, "description": "type unknown to the recorder", "type": "object"}
    return json.dumps(schema, sort_keys=True).encode()


def versions() -> dict[str, str]:
    """Versions of what wrote a file (metadata `liquidlab.versions`)."""
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version()}
    for dist in ("liquidlab", "mcap", "msgpack", "pyzmq", "numpy", "zstandard"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = "unknown"
    return out
