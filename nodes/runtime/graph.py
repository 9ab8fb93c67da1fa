"""Where a graph lives: its name, its private runtime directory and its hub's endpoints.

A graph is named by ``LIQUIDLAB_GRAPH`` (default ``default``). Its sockets are ipc files in a
per-user directory of mode 0700, so nothing listens on the network and other users cannot
connect. The hub holds an exclusive lock on ``hub.lock`` for its whole life: that lock, not the
socket files, says whether a hub is running (a second ipc bind would silently steal the path).

``LIQUIDLAB_HUB=tcp://HOST:PORT`` puts the hub on four tcp ports from PORT instead (publish,
subscribe, control, capture), for nodes on other machines. HOST is where the hub listens and
where nodes connect. A loopback HOST needs nothing more; any other HOST is refused unless
``LIQUIDLAB_KEYS`` names CURVE keys (keys.py), and then every tcp socket of the graph
authenticates with them.
"""

from __future__ import annotations

import fcntl
import functools
import ipaddress
import os
import random
import re
import socket
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

import zmq

from . import keys
from .errors import GraphConfigError, GraphError

__all__ = [
    "Endpoints",
    "GraphError",
    "bind",
    "connect",
    "endpoints",
    "free_tcp_port",
    "graph_name",
    "hub_pid",
    "hub_running",
    "take_hub_lock",
    "release_hub_lock",
]

GRAPH_ENV = "LIQUIDLAB_GRAPH"
HUB_ENV = "LIQUIDLAB_HUB"
DEFAULT_GRAPH = "default"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,39}")
_TCP = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(?P<port>[0-9]{1,5})")
#: The hub's sockets in port order from $LIQUIDLAB_HUB's PORT.
SOCKETS = ("pub", "sub", "ctl", "cap")
AUTO_HUB_LOG = "hub.log"  # an auto-started hub's output, in the graph's folder (hubspawn)


def graph_name(name: str | None = None) -> str:
    """The graph to use: `name`, else $LIQUIDLAB_GRAPH, else `default`; checked."""
    name = name or os.environ.get(GRAPH_ENV) or DEFAULT_GRAPH
    if not _NAME.fullmatch(name):
        raise GraphConfigError(f"bad graph name {name!r} (${GRAPH_ENV}): use 1-40 letters, digits, '_', '.', '-'")
    return name


def runtime_root() -> Path:
    """The per-user directory holding every graph (created with mode 0700, checked if it exists)."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    root = (
        Path(base) / "liquidlab"
        if base and os.path.isdir(base)
        else Path(tempfile.gettempdir()) / f"liquidlab-{os.getuid()}"
    )
    root.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = root.stat()
    if info.st_uid != os.getuid() or stat.S_IMODE(info.st_mode) & 0o077:
        raise GraphError(f"{root} must belong to you and have mode 0700 (it has {stat.S_IMODE(info.st_mode):o})")
    return root


@dataclass(frozen=True)
class Endpoints:
    """The hub's sockets for one graph: ipc files in `directory`, or tcp ports from `tcp`'s."""

    directory: Path
    #: (host, first port) from $LIQUIDLAB_HUB; None for ipc.
    tcp: tuple[str, int] | None = None

    @property
    def publish(self) -> str:
        """Publishers connect here (the hub's XSUB)."""
        return self._address(0)

    @property
    def subscribe(self) -> str:
        """Subscribers connect here (the hub's XPUB)."""
        return self._address(1)

    @property
    def control(self) -> str:
        """Registry, heartbeats, latched values (the hub's ROUTER)."""
        return self._address(2)

    @property
    def capture(self) -> str:
        """A copy of all traffic through the hub, for the recorder (the hub's capture PUB)."""
        return self._address(3)

    @property
    def lock(self) -> Path:
        """Held by the running hub (on its own machine)."""
        return self.directory / "hub.lock"

    @property
    def local(self) -> bool:
        """Whether the hub's address is on this machine (so its lock here says if it runs)."""
        return self.tcp is None or _is_local(self.tcp[0])

    def socket_files(self) -> list[Path]:
        return [] if self.tcp else [self.directory / n for n in SOCKETS]

    def _address(self, index: int) -> str:
        if self.tcp is None:
            return f"ipc://{self.directory / SOCKETS[index]}"
        host, port = self.tcp
        return f"tcp://{f'[{host}]' if ':' in host else host}:{port + index}"


def endpoints(name: str | None = None) -> Endpoints:
    """Endpoints of a graph; GraphError for a bad $LIQUIDLAB_HUB, or one beyond loopback
    without $LIQUIDLAB_KEYS. Its folder is made by what writes there (the hub's lock, an
    auto-started hub's log), not by asking: a query leaves nothing behind."""
    return Endpoints(runtime_root() / graph_name(name), _hub_address())


def connect(sock: zmq.Socket, endpoint: str) -> None:
    """Connect to one of the hub's endpoints, as a CURVE client on tcp when the graph has keys."""
    _tcp_options(sock, endpoint, server=False)
    sock.connect(endpoint)


def bind(sock: zmq.Socket, endpoint: str) -> None:
    """Listen on one of the hub's endpoints, as the CURVE server on tcp when the graph has keys."""
    _tcp_options(sock, endpoint, server=True)
    try:
        sock.bind(endpoint)
    except zmq.ZMQError as exc:  # a port in use, an address not this machine's: the setting is wrong
        raise GraphConfigError(f"the hub cannot listen on {endpoint}: {exc.strerror} (${HUB_ENV})") from None


def _tcp_options(sock: zmq.Socket, endpoint: str, server: bool) -> None:
    if not endpoint.startswith("tcp://"):
        return
    sock.setsockopt(zmq.IPV6, 1)  # [::1] and other IPv6 hosts; IPv4 ones work the same
    graph_keys = keys.from_env()
    if graph_keys:
        (graph_keys.server if server else graph_keys.client)(sock)


def _hub_address() -> tuple[str, int] | None:
    """(host, first port) of ``$LIQUIDLAB_HUB``, checked; None when unset (ipc)."""
    text = os.environ.get(HUB_ENV)
    if not text:
        return None
    match = _TCP.fullmatch(text)
    last = 65536 - len(SOCKETS)
    if not match or not 1 <= int(match["port"]) <= last:
        raise GraphConfigError(
            f"bad ${HUB_ENV} {text!r}: expected tcp://HOST:PORT, PORT the first of "
            f"{len(SOCKETS)} ports (1-{last}); unset it for ipc"
        )
    host = match["host"].strip("[]")
    graph_keys = keys.from_env()
    if graph_keys:
        graph_keys.check()  # a bad key is named here, before anything starts
    elif not _is_loopback(host):
        raise GraphConfigError(
            f"${HUB_ENV} {text!r} is beyond loopback: a graph listens there only with CURVE "
            f"authentication (make keys with `liquidlab keys DIR`, then set ${keys.KEYS_ENV}=DIR)"
        )
    return host, int(match["port"])


def _is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 or `localhost`; a name is taken for what it may resolve to elsewhere."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@functools.lru_cache(maxsize=16)
def _is_local(host: str) -> bool:
    """Whether `host` is an address of this machine: binding a throwaway socket to it works
    (no listen: nothing is opened to anyone). Cached: loops ask it, and a name may take a
    slow DNS lookup."""
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except socket.gaierror:
        return False
    for family, kind, _, _, address in infos:
        with socket.socket(family, kind) as probe:
            try:
                probe.bind((address[0], 0))
            except OSError:
                continue
            return True
    return False


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A PORT for ``$LIQUIDLAB_HUB=tcp://HOST:PORT``: the first of four consecutive ports that
    nothing holds on `host` now (tests and benchmarks; a lab picks its own fixed port). Chosen
    below Linux's ephemeral range (32768 and up), where outgoing connections take their ports,
    so none can take one before the hub binds it."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    for _ in range(200):
        base = random.randrange(20000, 32768 - len(SOCKETS))
        held = []
        try:
            for port in range(base, base + len(SOCKETS)):
                probe = socket.socket(family)
                held.append(probe)
                probe.bind((host, port))
            return base
        except OSError:
            continue
        finally:
            for probe in held:
                probe.close()
    raise GraphError(f"no {len(SOCKETS)} consecutive free ports on {host}")


def hub_running(name: str | None = None) -> bool:
    """Whether a hub holds the graph's lock right now. A hub on another machine has no lock
    here: it is taken to run (whoever asks it something is told if it does not answer)."""
    ep = endpoints(name)
    if not ep.local:
        return True
    lock = ep.lock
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
    while True:
        try:
            fd = os.open(ep.lock, os.O_RDWR | os.O_CREAT, 0o600)
        except FileNotFoundError:  # the folder went with a hub that just left
            ep.directory.mkdir(mode=0o700, exist_ok=True)
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:  # the file locked must still be the one at the path: a hub that left unlinked it
            if os.stat(ep.lock).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    # Write before truncating, so a reader never sees an empty file (only a pid, old or new).
    text = f"{os.getpid()}\n".encode()
    os.pwrite(fd, text, 0)
    os.ftruncate(fd, len(text))
    return fd


def release_hub_lock(ep: Endpoints, fd: int) -> None:
    """Leave the graph as a hub that exits cleanly: its lock file unlinked while still held
    (a hub starting now then locks a new one, see `take_hub_lock`), and the graph's folder
    removed when nothing else is in it."""
    ep.lock.unlink(missing_ok=True)
    os.close(fd)
    try:
        ep.directory.rmdir()
    except OSError:
        pass  # another process's files (a log, a snapshot, a new hub's lock) are there


def hub_pid(name: str | None = None) -> int | None:
    """The pid of the graph's running hub on this machine, or None."""
    if not endpoints(name).local or not hub_running(name):
        return None  # a hub elsewhere: the lock file here may be an old local hub's
    try:
        return int(endpoints(name).lock.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
