"""Snapshots: a stateful node's own state on disk, so that a respawned node goes on from it.

DESIGN 2.4: a liquid or colour node killed with SIGKILL resumes from its state as it was at
most 0.1 s before, not from the scene. Each such node saves its state every
:data:`PERIOD_S` into the launch's state folder, and reads it back when it starts again.

A file rather than the hub: a file outlives the hub as well as the node, so the two dying
together still recover, and the hub stays a message switch. The file is written to a
temporary name and renamed over the last one, so a reader sees a whole snapshot or the one
before; a SIGKILL leaves the page cache alone, so there is no fsync (a power cut is not a
fault the lab survives).

The launcher gives every launch a new state folder (``LIQUIDLAB_STATE_DIR``, mode 0700) and a
random id (``LIQUIDLAB_LAUNCH_ID``); a node started outside a launch keeps no snapshots. A
file is a magic line, a JSON header line and the pickled state. Before anything is unpickled,
the header must match this launch, this node's name and kind, the snapshot format and the
node's context (the digest of its scene), and the payload its size and CRC-32: a corrupt or
foreign snapshot is refused with the reason, and the node starts from its scene. Pickle keeps
the model's own objects (numpy arrays, the random generator's state) exactly; only a file
that this launch wrote in its own folder gets as far as being unpickled.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MAGIC = b"liquidlab snapshot\n"
FORMAT = 1
PERIOD_S = 0.08  # saved this often: with a timer's lateness, at most 0.1 s old when read
STATE_DIR_ENV = "LIQUIDLAB_STATE_DIR"
LAUNCH_ID_ENV = "LIQUIDLAB_LAUNCH_ID"


class SnapshotRefused(ValueError):
    """A snapshot that cannot be used: names the file and the reason."""


def digest(value: Any) -> str:
    """A short, stable digest of a JSON-able value (a scene as a dict): the snapshot's context."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SnapshotFile:
    """One node's snapshot file in a launch's state folder.

    ``context`` ties it to what the state was made from (the scene's :func:`digest`): a
    snapshot of another scene is refused as foreign.
    """

    folder: Path
    launch: str
    name: str
    kind: str
    context: str

    @property
    def path(self) -> Path:
        return self.folder / f"{self.name}.snapshot"

    def _header(self, tick: int, payload: bytes) -> dict:
        return {
            "format": FORMAT,
            "launch": self.launch,
            "name": self.name,
            "kind": self.kind,
            "context": self.context,
            "tick": tick,
            "size": len(payload),
            "crc32": zlib.crc32(payload),
        }

    def save(self, state: Any, tick: int) -> int:
        """Write ``state`` (any picklable object) for simulation tick ``tick``; returns the bytes written."""
        payload = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
        header = json.dumps(self._header(tick, payload)).encode() + b"\n"
        partial = self.path.with_suffix(".partial")
        with open(partial, "wb") as f:
            f.write(MAGIC + header)
            f.write(payload)
        os.replace(partial, self.path)
        return len(MAGIC) + len(header) + len(payload)

    def load(self) -> tuple[Any, int] | None:
        """The saved state and its tick; None when there is no snapshot.

        Raises SnapshotRefused (naming the file and the reason) for a corrupt or foreign one.
        """
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return None
        if not data.startswith(MAGIC):
            raise SnapshotRefused(f"{self.path}: not a liquidlab snapshot")
        line, _, payload = data[len(MAGIC) :].partition(b"\n")
        try:
            header = json.loads(line)
        except ValueError:
            raise SnapshotRefused(f"{self.path}: unreadable header") from None
        if not isinstance(header, dict):
            raise SnapshotRefused(f"{self.path}: unreadable header")
        expected = self._header(header.get("tick", 0), payload)
        for key in ("format", "launch", "name", "kind", "context", "size", "crc32"):
            if header.get(key) != expected[key]:
                what = "corrupt" if key in ("size", "crc32") else "foreign"
                raise SnapshotRefused(
                    f"{self.path}: {what}: {key} is {header.get(key)!r}, this node's is {expected[key]!r}"
                )
        try:
            return pickle.loads(payload), int(header["tick"])
        except Exception as exc:  # a class that changed shape since it was written
            raise SnapshotRefused(f"{self.path}: cannot be read back: {exc}") from None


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
    still scene writes nothing). A refused snapshot is logged and counted (``refused_snapshots``).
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
        if self.file is None or (captured := self.capture()) is None:
            return
        try:
            self.file.save(*captured)
        except Exception as exc:  # a full disk, an unpicklable object: the node runs on without
            self.node.count("snapshot_errors", f"cannot save {self.file.path}: {exc}")
            return
        self.saved += 1
