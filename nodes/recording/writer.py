"""`RecordingWriter`: one MCAP file of wire frames, with per-topic statistics and drop counts."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from liquidlab.messages import codec

from . import format as fmt

CHUNK_SIZE = 4 << 20


@dataclass
class TopicStats:
    """What was written for one topic (metadata `liquidlab.topics`, `liquidlab.drops`)."""

    type: str
    latched: bool
    count: int = 0
    bytes: int = 0
    first_ns: int = 0
    last_ns: int = 0
    gaps: int = 0
    publishers: int = 0
    last_seq: dict[str, int] = field(default_factory=dict, repr=False)

    def add(self, envelope: codec.Envelope, size: int, log_time: int) -> None:
        if not self.count:
            self.first_ns = log_time
        self.count += 1
        self.bytes += size
        self.last_ns = log_time
        last = self.last_seq.get(envelope.publisher)
        if last is None:
            self.publishers += 1
        if last is not None and envelope.seq > last + 1:
            self.gaps += envelope.seq - last - 1
        if last is None or envelope.seq > last:
            self.last_seq[envelope.publisher] = envelope.seq

    def summary(self) -> dict:
        out = asdict(self)
        del out["last_seq"]
        return out


class RecordingWriter:
    """Writes wire messages to one MCAP file (zstd chunks); `close()` adds stats and the summary.

    Parameters
    ----------
    path : Path
        The file to create (replaced if it exists).
    chunk_size : int, default: 4 MiB
        Uncompressed chunk size; `flush()` also ends a chunk, which bounds what a crash loses.
    compression : str, default: "zstd"
        "zstd", "lz4" or "none".
    fsync : bool, default: False
        Also fsync on every flush (survives power loss, not only a killed process).
    """

    def __init__(self, path: Path, chunk_size: int = CHUNK_SIZE, compression: str = "zstd", fsync: bool = False):
        self.path = Path(path)
        self.fsync = fsync
        self._file = open(self.path, "wb")
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        self._w = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._w.start(profile="", library=f"liquidlab {fmt.versions()['liquidlab']}")
        self._w.add_metadata(fmt.VERSIONS, fmt.versions())
        self._file.flush()  # a file killed before its first flush is still a (empty) recording
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self.topics: dict[str, TopicStats] = {}
        self.overflow = 0
        self.closed = False

    @property
    def size(self) -> int:
        """Bytes written to the file so far."""
        return self._file.tell()

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.topics.values())

    def add(self, frames: Sequence, log_time: int, envelope: codec.Envelope | None = None) -> None:
        """Write one wire message received at `log_time` (ns); DecodeError on a bad envelope."""
        envelope = envelope or codec.parse_envelope(frames)
        data = fmt.pack_frames(frames)
        channel = self._channel(envelope)
        self._w.add_message(
            channel_id=channel,
            log_time=log_time,
            data=data,
            publish_time=envelope.t_pub,
            sequence=envelope.seq & fmt.SEQ_MASK,
        )
        self.topics[envelope.topic].add(envelope, len(data), log_time)

    def attach(self, name: str, data: bytes, media_type: str = "text/plain") -> None:
        """Add an attachment (a scene, a launch description)."""
        now = time.time_ns()
        self._w.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)

    def metadata(self, name: str, values: Mapping[str, object]) -> None:
        self._w.add_metadata(name, {k: str(v) for k, v in values.items()})

    def flush(self) -> None:
        """End the open chunk and hand everything to the OS (and the disk, with fsync)."""
        self._w.flush()
        if self.fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        """Write the topic stats and drops, the summary and the footer; close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            self._w.flush()
            self.metadata(fmt.TOPICS, {t: json.dumps(s.summary()) for t, s in self.topics.items()})
            self.metadata(fmt.DROPS, self.drops())
            self._w.finish()
        finally:
            self._file.close()

    def drops(self) -> dict[str, int]:
        """Gaps per topic (lost between publisher and file), overflow, and their total."""
        gaps = {t: s.gaps for t, s in self.topics.items() if s.gaps}
        return {"total": sum(gaps.values()) + self.overflow, "overflow": self.overflow, **gaps}

    def _channel(self, envelope: codec.Envelope) -> int:
        key = (envelope.topic, envelope.type)
        channel = self._channels.get(key)
        if channel is None:
            schema = self._schemas.get(envelope.type)
            if schema is None:
                schema = self._w.register_schema(envelope.type, fmt.SCHEMA_ENCODING, fmt.schema_data(envelope.type))
                self._schemas[envelope.type] = schema
            meta = {
                "type": envelope.type,
                "version": str(envelope.version),
                "latched": "true" if envelope.latched else "false",
            }
            channel = self._w.register_channel(envelope.topic, fmt.MESSAGE_ENCODING, schema, meta)
            self._channels[key] = channel
            self.topics.setdefault(envelope.topic, TopicStats(envelope.type, envelope.latched))
        return channel
