"""Where a graph lives: its name, its private runtime directory and its hub's endpoints.

A graph is named by ``LIQUIDLAB_GRAPH`` (default ``default``). Its sockets are ipc files in a
per-user directory of mode 0700, so nothing listens on the network and other users cannot
connect. The hub holds an exclusive lock on ``hub.lock`` for its whole life: that lock, not the
socket files, says whether a hub is running (a second ipc bind would silently steal the path).
"""

from __future__ import annotations

import fcntl
import os
import re
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .errors import GraphError

__all__ = ["Endpoints", "GraphError", "endpoints", "graph_name", "hub_pid", "hub_running", "take_hub_lock"]

GRAPH_ENV = "LIQUIDLAB_GRAPH"
DEFAULT_GRAPH = "default"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,39}")


def graph_name(name: str | None = None) -> str:
    """The graph to use: `name`, else $LIQUIDLAB_GRAPH, else `default`; checked."""
    name = name or os.environ.get(GRAPH_ENV) or DEFAULT_GRAPH
    if not _NAME.fullmatch(name):
        raise GraphError(f"bad graph name {name!r} (${GRAPH_ENV}): use 1-40 letters, digits, '_', '.', '-'")
    return name


def runtime_root() -> Path:
    """The per-user directory holding every graph (created with mode 0700, checked if it exists)."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    root = Path(base) / "liquidlab" if base and os.path.isdir(base) else Path(tempfile.gettempdir()) / f"liquidlab-{os.getuid()}"
    root.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = root.stat()
    if info.st_uid != os.getuid() or stat.S_IMODE(info.st_mode) & 0o077:
        raise GraphError(f"{root} must belong to you and have mode 0700 (it has {stat.S_IMODE(info.st_mode):o})")
    return root


@dataclass(frozen=True)
class Endpoints:
    """The hub's sockets for one graph."""

    directory: Path

    @property
    def publish(self) -> str:
        """Publishers connect here (the hub's XSUB)."""
        return f"ipc://{self.directory / 'pub'}"

    @property
    def subscribe(self) -> str:
        """Subscribers connect here (the hub's XPUB)."""
        return f"ipc://{self.directory / 'sub'}"

    @property
    def control(self) -> str:
        """Registry, heartbeats, latched values (the hub's ROUTER)."""
        return f"ipc://{self.directory / 'ctl'}"

    @property
    def capture(self) -> str:
        """A copy of all traffic through the hub, for the recorder (the hub's capture PUB)."""
        return f"ipc://{self.directory / 'cap'}"

    @property
    def lock(self) -> Path:
        return self.directory / "hub.lock"

    def socket_files(self) -> list[Path]:
        return [self.directory / n for n in ("pub", "sub", "ctl", "cap")]


def endpoints(name: str | None = None) -> Endpoints:
    """Endpoints of a graph (its directory is created if needed)."""
    directory = runtime_root() / graph_name(name)
    directory.mkdir(mode=0o700, exist_ok=True)
    return Endpoints(directory)


def hub_running(name: str | None = None) -> bool:
    """Whether a hub holds the graph's lock right now."""
    lock = endpoints(name).lock
    try:
        fd = os.open(lock, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def take_hub_lock(ep: Endpoints) -> int | None:
    """Take the graph's hub lock; the fd to keep open, or None if another hub holds it."""
    fd = os.open(ep.lock, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    # Write before truncating, so a reader never sees an empty file (only a pid, old or new).
    text = f"{os.getpid()}\n".encode()
    os.pwrite(fd, text, 0)
    os.ftruncate(fd, len(text))
    return fd


def hub_pid(name: str | None = None) -> int | None:
    """The pid of the graph's running hub, or None."""
    if not hub_running(name):
        return None
    try:
        return int(endpoints(name).lock.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
