"""Snapshots: a stateful node's own state on disk, so that a respawned node goes on from it.

DESIGN 2.4: a liquid or colour node killed with SIGKILL resumes from its state as it was at
most 0.1 s before, not from the scene. Each such node saves its state every
:data:`PERIOD_S` into the launch's state folder, and reads it back when it starts again.

A file rather than the hub: a file outlives the hub as well as the node, so the two dying
together still recover, and the hub stays a message switch. A node has two files, written in
turn and in place (a new file each time costs more than the pickling: the pages are allocated
again), each with a sequence number: a kill in the middle of a write leaves the other whole,
and the newer whole one is read. A SIGKILL leaves the page cache alone, so there is no fsync
(a power cut is not a fault the lab survives).

The launcher gives every launch a new state folder (``LIQUIDLAB_STATE_DIR``, mode 0700) and a
random id (``LIQUIDLAB_LAUNCH_ID``); a node started outside a launch keeps no snapshots. A
file is a magic line, a JSON header line and the state pickled with its arrays out of band
(protocol 5: written from their own memory, not copied into the pickle first). Before
anything is unpickled, the header must match this launch, this node's name and kind, the
snapshot format and the node's context (the digest of its scene), the pickle stream its CRC-32,
and the file must end with the trailer of the same save (its sequence number), which a write
cut short never reaches: a corrupt or foreign snapshot is refused with the reason, and the node
starts from its scene. The arrays' bytes have no checksum of their own: a CRC over megabytes
costs more than the rest of a save, and what a kill leaves behind is a write cut short, which
the trailer tells. Pickle keeps the model's own objects (numpy arrays, the random generator's state)
exactly; only a file that this launch wrote in its own folder gets as far as being unpickled.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import time
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MAGIC = b"liquidlab snapshot\n"
FORMAT = 3
PERIOD_S = 0.08  # saved this often: with a timer's lateness, at most 0.1 s old when read
SLOTS = 2  # files written in turn
ALIGN = 64  # bytes: each array starts at a multiple of this in the file, and in memory when read
IOV_MAX = 1024  # buffers one pwritev takes (POSIX's minimum; Linux's value)
STATE_DIR_ENV = "LIQUIDLAB_STATE_DIR"
LAUNCH_ID_ENV = "LIQUIDLAB_LAUNCH_ID"


class SnapshotRefused(ValueError):
    """A snapshot that cannot be used: names the file and the reason."""


def digest(value: Any) -> str:
    """A short, stable digest of a JSON-able value (a scene as a dict): the snapshot's context."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class SnapshotFile:
    """One node's snapshot files in a launch's state folder.

    ``context`` ties them to what the state was made from (the scene's :func:`digest`): a
    snapshot of another scene is refused as foreign. ``seq`` is the newest save read or
    written; the next goes to the other file.
    """

    folder: Path
    launch: str
    name: str
    kind: str
    context: str
    seq: int = 0

    @property
    def paths(self) -> list[Path]:
        return [self.folder / f"{self.name}.{slot}.snapshot" for slot in range(SLOTS)]

    @property
    def path(self) -> Path:
        """The file of the newest save read or written."""
        return self.paths[self.seq % SLOTS]

    def _header(self, tick: int) -> dict:
        return {
            "format": FORMAT,
            "launch": self.launch,
            "name": self.name,
            "kind": self.kind,
            "context": self.context,
            "tick": tick,
        }

    def save(self, state: Any, tick: int) -> int:
        """Write ``state`` (any picklable object) for simulation tick ``tick``; returns the bytes written."""
        buffers: list[pickle.PickleBuffer] = []
        stream = pickle.dumps(state, protocol=5, buffer_callback=buffers.append)
        parts: list[bytes | memoryview] = [stream, *(b.raw() for b in buffers)]
        self.seq += 1
        sizes = [len(part) for part in parts]
        header = self._header(tick) | {"seq": self.seq, "sizes": sizes, "crc32": zlib.crc32(stream)}
        chunks: list[bytes | memoryview] = [MAGIC + json.dumps(header).encode() + b"\n"]
        offset = len(chunks[0])
        for part in parts:
            chunks += [_padding(offset), part]
            offset += len(chunks[-2]) + len(part)
        chunks.append(_trailer(self.seq))
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT, 0o600)  # in place: see the module docstring
        try:
            return _write_all(fd, chunks)
        finally:
            os.close(fd)

    def load(self) -> tuple[Any, int] | None:
        """The newest whole saved state and its tick; None when there is no snapshot.

        Raises SnapshotRefused (naming the file and the reason) when every file is corrupt or
        foreign.
        """
        whole, refused = [], []
        for path in self.paths:
            try:
                whole.append(self._checked(path))
            except FileNotFoundError:
                continue
            except SnapshotRefused as exc:
                refused.append(exc)
        if not whole:
            if refused:
                raise refused[0]
            return None
        path, header, parts = max(whole, key=lambda found: found[1]["seq"])
        self.seq = header["seq"]
        try:
            return pickle.loads(parts[0], buffers=parts[1:]), int(header["tick"])
        except Exception as exc:  # a class that changed shape since it was written
            raise SnapshotRefused(f"{path}: cannot be read back: {exc}") from None

    def _checked(self, path: Path) -> tuple[Path, dict, list[memoryview]]:
        """One file's header and its payload's parts (views of a writable copy, so that the
        arrays unpickled over them can be written), once they have passed every check."""
        data = bytearray(path.read_bytes())
        if not data.startswith(MAGIC):
            raise SnapshotRefused(f"{path}: not a liquidlab snapshot")
        end = data.find(b"\n", len(MAGIC))
        try:
            header = json.loads(data[len(MAGIC) : end])
            sizes, seq = [int(size) for size in header["sizes"]], int(header["seq"])
        except (ValueError, TypeError, KeyError):
            raise SnapshotRefused(f"{path}: unreadable header") from None
        expected = self._header(header.get("tick", 0))
        for key in ("format", "launch", "name", "kind", "context"):
            if header.get(key) != expected[key]:
                theirs, ours = header.get(key), expected[key]
                raise SnapshotRefused(f"{path}: foreign: {key} is {theirs!r}, this node's is {ours!r}")
        view, offset, parts = memoryview(data), end + 1, []
        for size in sizes:
            offset += len(_padding(offset))
            parts.append(view[offset : offset + size])
            offset += size
        trailer = _trailer(seq)
        if data[offset : offset + len(trailer)] != trailer:
            raise SnapshotRefused(f"{path}: corrupt: size: save {seq} was cut short (no trailer at byte {offset})")
        if zlib.crc32(parts[0]) != header.get("crc32"):
            raise SnapshotRefused(f"{path}: corrupt: crc32 of the pickle is not the header's {header.get('crc32')!r}")
        return path, header, parts


def _write_all(fd: int, chunks: list[bytes | memoryview]) -> int:
    """Write ``chunks`` in order from the start of ``fd``, in as few system calls as the OS
    takes (one, unless it writes less than asked); return the bytes written."""
    views = [memoryview(chunk).cast("B") for chunk in chunks if len(chunk)]
    total = 0
    while views:
        done = os.pwritev(fd, views[:IOV_MAX], total)
        total += done
        while views and done >= len(views[0]):
            done -= len(views.pop(0))
        if views:
            views[0] = views[0][done:]
    return total


def _padding(offset: int) -> bytes:
    return bytes(-offset % ALIGN)


def _trailer(seq: int) -> bytes:
    """What ends save number ``seq``: found at the end only when the whole save was written."""
    return b"\nend of liquidlab snapshot %d\n" % seq


def snapshot_file(name: str, kind: str, context: str, env: Mapping[str, str] = os.environ) -> SnapshotFile | None:
    """This node's snapshot file, or None outside a launch (no state folder given)."""
    folder = env.get(STATE_DIR_ENV)
    if not folder:
        return None
    return SnapshotFile(Path(folder), env.get(LAUNCH_ID_ENV, ""), name, kind, context)


class Keeper:
    """A node's side: read its snapshot once its context is known, then save ``capture()``
    every :data:`PERIOD_S`.

    ``capture() -> (state, tick) | None``: None when nothing changed since the last save (a
    still scene writes nothing). A refused snapshot is logged and counted (``refused_snapshots``);
    the node's counters also say how many were saved (``snapshots``) and the CPU time they took
    (``snapshot_cpu_us``: what keeping the state recoverable costs, `bench lab`).
    """

    def __init__(self, node, capture: Callable[[], tuple[Any, int] | None]) -> None:
        self.node, self.capture = node, capture
        self.file: SnapshotFile | None = None
        self.saved = 0
        self._timer = None

    def restore(self, context: str) -> tuple[Any, int] | None:
        """The state this node saved for ``context`` before it died, or None (none, refused, or
        outside a launch); from now on its state is saved for that context."""
        self.file = snapshot_file(self.node.name, self.node.kind, context)
        if self.file is None:
            return None
        if self._timer is None:
            self._timer = self.node.timer(PERIOD_S, self.save)
        try:
            found = self.file.load()
        except SnapshotRefused as exc:
            self.node.count("refused_snapshots", f"{exc}: starting from the scene")
            return None
        if found is not None:
            self.node.log.info("resuming from %s (tick %d)", self.file.path, found[1])
        return found

    def save(self) -> None:
        if self.file is None:
            return
        started = time.thread_time()
        try:
            if (captured := self.capture()) is None:
                return
            self.file.save(*captured)
        except Exception as exc:  # a full disk, an unpicklable object: the node runs on without
            self.node.count("snapshot_errors", f"cannot save {self.file.path}: {exc}")
            return
        finally:
            spent_us = round(1e6 * (time.thread_time() - started))
            self.node.counters["snapshot_cpu_us"] = self.node.counters.get("snapshot_cpu_us", 0) + spent_us
        self.saved += 1
        self.node.count("snapshots")
