"""CURVE keys of a graph whose hub listens on tcp (ZeroMQ's CurveZMQ; the hub checks them by ZAP).

`liquidlab keys DIR` makes the folder, in ``zmq.auth``'s certificate format, and
``$LIQUIDLAB_KEYS`` names it in every process of the graph:

- ``hub.key``, ``hub.key_secret``: the hub's pair (the secret one is needed only where the hub runs);
- ``node.key``, ``node.key_secret``: the pair every node and tool presents;
- ``authorized/``: the public keys the hub lets in (``node.key``, and one per client);
- ``clients/NAME/``: with ``liquidlab keys DIR --client NAME``, a machine's own folder (its own
  node pair and ``hub.key``) to copy there, so that it can be revoked alone.

A machine that runs nodes but no hub needs ``hub.key`` and ``node.key_secret``. As ssh asks of
its keys, secret files must be readable by their owner only, and the folder and ``authorized/``
must be the user's own and writable by no one else (or anyone could add a key, or swap the
hub's): anything else is refused with its path, not used.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import stat
import time
from dataclasses import dataclass
from pathlib import Path

import zmq
import zmq.auth

from .errors import GraphConfigError

KEYS_ENV = "LIQUIDLAB_KEYS"
HUB, NODE, AUTHORIZED = "hub", "node", "authorized"
#: The ZAP domain of the hub's sockets, enforced: with no handler answering for it, a CURVE
#: server refuses every client (without enforcement libzmq would let every key in).
ZAP_DOMAIN = b"liquidlab"


@dataclass(frozen=True)
class Keys:
    """A key folder; sets the CURVE options of a socket as the hub (server) or a node (client)."""

    folder: Path

    @property
    def authorized(self) -> Path:
        return self.folder / AUTHORIZED

    def server(self, sock: zmq.Socket) -> None:
        sock.curve_publickey, sock.curve_secretkey = _secret_pair(self.folder / f"{HUB}.key_secret")
        sock.setsockopt(zmq.ZAP_DOMAIN, ZAP_DOMAIN)
        sock.setsockopt(zmq.ZAP_ENFORCE_DOMAIN, 1)
        sock.curve_server = True

    def check(self) -> None:
        """Raise GraphConfigError now for a key a node would need and could not use."""
        _public(self.folder / f"{HUB}.key")
        _secret_pair(self.folder / f"{NODE}.key_secret")

    def client(self, sock: zmq.Socket) -> None:
        sock.curve_serverkey = _public(self.folder / f"{HUB}.key")
        sock.curve_publickey, sock.curve_secretkey = _secret_pair(self.folder / f"{NODE}.key_secret")


class Gate:
    """The hub's ZAP check of a CURVE client (`ThreadAuthenticator.configure_curve_callback`):
    lets in the public keys in `folder`, read once, and counts and logs the others."""

    def __init__(self, folder: Path, log: logging.Logger):
        _private_folder(folder)
        self.allowed = set(zmq.auth.load_certificates(str(folder)))  # z85 public keys
        self.refused = 0
        self._log, self._last_warning = log, 0.0

    def callback(self, domain: str, client_key: bytes) -> bool:
        if client_key in self.allowed:
            return True
        self.refused += 1
        now = time.monotonic()
        if now - self._last_warning > 1.0:  # rate-limited: a stranger retrying must not flood the log
            self._last_warning = now
            self._log.warning(
                "refused a client whose key is not authorized: %s (%d refused so far)",
                client_key.decode(errors="replace"),
                self.refused,
            )
        return False


def from_env() -> Keys | None:
    """The folder ``$LIQUIDLAB_KEYS`` names, or None when it is unset."""
    text = os.environ.get(KEYS_ENV)
    if not text:
        return None
    folder = Path(text).expanduser()
    if not folder.is_dir():
        raise GraphConfigError(f"${KEYS_ENV} {text!r} is not a folder (make one with `liquidlab keys {text}`)")
    _private_folder(folder)
    return Keys(folder)


def _private_folder(folder: Path) -> None:
    info = folder.stat()
    if info.st_uid != os.getuid() or stat.S_IMODE(info.st_mode) & 0o022:
        raise GraphConfigError(
            f"{folder}: a key folder must be yours and writable by you only "
            f"(it has mode {stat.S_IMODE(info.st_mode):o}; chmod 700 it)"
        )


def create(folder: Path, client: str | None = None) -> list[Path]:
    """Make the key folder (mode 0700) or complete it; keys already there are kept. With
    `client`, also a folder of that machine's own: ``clients/NAME/`` with a node pair of its
    own and ``hub.key``, ready to copy there, its public key in ``authorized/NAME.key`` (delete
    that file and restart the hub to revoke the machine). Returns the files written."""
    if not folder.exists():
        folder.mkdir(mode=0o700, parents=True)
    elif not folder.is_dir():
        raise GraphConfigError(f"{folder}: not a folder")
    _private_folder(folder)  # an existing one others may write would be refused when used
    made = _pairs(folder, (HUB, NODE))
    authorized = folder / AUTHORIZED
    authorized.mkdir(mode=0o700, exist_ok=True)
    made += _authorize(folder / f"{NODE}.key", authorized / f"{NODE}.key", folder / f"{NODE}.key" in made)
    if client is not None:
        if not _CLIENT.fullmatch(client) or client in (HUB, NODE):
            raise GraphConfigError(
                f"--client {client!r}: use 1-40 letters, digits, '_', '.', '-' (not {HUB!r} or {NODE!r})"
            )
        (folder / "clients").mkdir(mode=0o700, exist_ok=True)
        home = folder / "clients" / client
        home.mkdir(mode=0o700, exist_ok=True)
        made += _pairs(home, (NODE,))
        if not (home / f"{HUB}.key").exists():
            made.append(Path(shutil.copy(folder / f"{HUB}.key", home / f"{HUB}.key")))
        made += _authorize(home / f"{NODE}.key", authorized / f"{client}.key", home / f"{NODE}.key" in made)
    return made


_CLIENT = re.compile(r"[A-Za-z0-9_.-]{1,40}")


def _pairs(folder: Path, names) -> list[Path]:
    """The key pairs `names` in `folder` that are not there yet (secrets at 0600); the files."""
    made = []
    for name in names:
        if not (folder / f"{name}.key_secret").exists():
            public, secret = zmq.auth.create_certificates(str(folder), name)
            Path(secret).chmod(0o600)
            made += [Path(public), Path(secret)]
    return made


def _authorize(public: Path, entry: Path, renewed: bool) -> list[Path]:
    """`public` as the hub's `entry` in authorized/, unless there already (a renewed pair
    replaces the old key)."""
    if entry.exists() and not renewed:
        return []
    return [Path(shutil.copy(public, entry))]


def _public(path: Path) -> bytes:
    return _load(path)[0]


def _secret_pair(path: Path) -> tuple[bytes, bytes]:
    if path.exists() and stat.S_IMODE(path.stat().st_mode) & 0o077:
        raise GraphConfigError(f"{path}: a secret key must be readable by its owner only (chmod 600 it)")
    public, secret = _load(path)
    if secret is None:
        raise GraphConfigError(f"{path}: holds no secret key")
    return public, secret


def _load(path: Path) -> tuple[bytes, bytes | None]:
    if not path.exists():
        raise GraphConfigError(f"{path}: no such key (make the folder with `liquidlab keys {path.parent}`)")
    try:
        return zmq.auth.load_certificate(str(path))
    except (ValueError, OSError) as exc:
        raise GraphConfigError(f"{path}: not a key file ({exc})") from None
