"""The ISOTRAK II driver's serial side: open, configure, read, watch and reconnect (pyserial).

``TrackerPort.poll(timeout_s)`` is the whole interface for a node: it connects when needed
(with back-off), reads what has arrived, and returns the parsed samples; ``status`` says how
the link is. It blocks for at most ``timeout_s``, except while (re)connecting, when the
handshake takes up to ``drain_s + reply_timeout_s`` (plus ``reset_wait_s`` if ``reset``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import select
import time
from dataclasses import dataclass

import serial

from . import protocol
from .protocol import Parser, Sample
from .records import Layout

STATUSES = ("ok", "stale", "resyncing", "disconnected", "baud-mismatch")


class TrackerError(ValueError):
    """The tracker cannot be used as configured; the message names the port and the reason."""


class BaudMismatchError(TrackerError):
    """Bytes arrive but none of them make sense at the configured baud rate and framing."""


class NoReplyError(TrackerError):
    """The port opened but the device did not answer."""


class DeviceError(TrackerError):
    """The device answered a configuration command with an error record."""


@dataclass(frozen=True)
class PortConfig:
    """How to reach and set up the tracker.

    Attributes
    ----------
    path : str
        Serial device path.
    baud : int
        Line rate; 8N1 always (binary output needs 8 bits).
    binary : bool
        Packed binary records (``f``) instead of ASCII (``F``).
    centimetres : bool
        Device units ``u`` (cm) or ``U`` (inches); samples are always in cm.
    items : tuple of int, optional
        Output list; default (2, 4, 1) for ASCII and (2, 4, 11) for binary: binary records
        have no checksum, and the parser cross-checks the Euler angles against the quaternion
        to reject records cut by garbage. Items 0 and 1 are UNCONFIRMED in binary and refused.
    rtscts, dsrdtr, xonxoff : bool
        Host flow control (whether the device honours RTS/CTS is UNCONFIRMED; it works
        without). ``xonxoff`` is refused with binary output: packed bytes can be 0x11 or
        0x13, which the host tty would swallow.
    reset : bool
        Send Ctrl-Y on connect and wait ``reset_wait_s`` (VRPN waits 20 s on hardware).
    quiet_s, drain_s, reply_timeout_s : float
        After ``c``, read until the line is quiet for ``quiet_s`` (at most ``drain_s``); wait
        at most ``reply_timeout_s`` for the ``S`` reply.
    stale_after_s, reconnect_after_s : float
        Silence that makes the status ``stale``; silence after which the port is reopened.
    backoff_s : tuple of float
        First and largest wait between connection attempts (doubling in between).
    junk_limit : int
        Discarded bytes without a good record after which the link is re-established.
    resync_hold_s : float
        How long the status stays ``resyncing`` after bytes were discarded.
    euler_full_scale_deg, status_letters
        UNCONFIRMED format details, see ``records.Layout``.
    """

    path: str
    baud: int = 115200
    binary: bool = False
    centimetres: bool = True
    items: tuple[int, ...] | None = None
    rtscts: bool = False
    dsrdtr: bool = False
    xonxoff: bool = False
    reset: bool = False
    reset_wait_s: float = 20.0
    quiet_s: float = 0.05
    drain_s: float = 0.5
    reply_timeout_s: float = 0.5
    stale_after_s: float = 0.25
    reconnect_after_s: float = 1.0
    backoff_s: tuple[float, float] = (0.05, 1.0)
    junk_limit: int = 512
    resync_hold_s: float = 0.5
    euler_full_scale_deg: float = 180.0
    status_letters: bool = False

    @classmethod
    def from_params(cls, port: str, baud: int = 115200, fmt: str = "ascii", **kw) -> PortConfig:
        """From the node parameters ``port``, ``baud`` and ``format`` (``fmt``: ascii | binary).

        Raises
        ------
        TrackerError
            For an unknown format or a baud rate that is not a positive integer.
        """
        if fmt not in ("ascii", "binary"):
            raise TrackerError(f"tracker parameter format: {fmt!r} is not 'ascii' or 'binary'")
        if not isinstance(baud, int) or baud <= 0:
            raise TrackerError(f"tracker parameter baud: {baud!r} is not a positive integer")
        return cls(port, baud, binary=fmt == "binary", **kw)

    def layout(self) -> Layout:
        """The record layout this configuration asks the device for."""
        items = self.items or ((2, 4, 11) if self.binary else (2, 4, 1))
        if self.binary and self.xonxoff:
            raise TrackerError(
                f"{self.path}: xonxoff with binary output would swallow data "
                "bytes 0x11/0x13; use rtscts or no flow control"
            )
        if self.binary and (0 in items or 1 in items):
            raise TrackerError(
                f"{self.path}: output list {list(items)}: items 0 and 1 are "
                "not known to be sent in binary; leave them out"
            )
        return Layout(tuple(items), self.binary, self.euler_full_scale_deg, self.status_letters)


class TrackerPort:
    """A polled ISOTRAK II connection that survives unplugging and bad data.

    Use it from one thread: call ``poll`` in a loop, read ``status``, ``error`` and
    ``counters`` between calls, ``close`` at the end. A node maps each ``Sample`` to
    ``/tracker/samples`` (with ``status``) and, through ``Calibration.pose``, to
    ``/input/pose``.

    Parameters
    ----------
    config : PortConfig
    clock : callable, default: time.monotonic
        Seconds, for the status timers.
    """

    def __init__(self, config: PortConfig, clock=time.monotonic) -> None:
        self.config = config
        self.layout = config.layout()
        self.clock = clock
        self.parser = Parser(self.layout, inches=not config.centimetres)
        self.error: str | None = None
        self.reconnects = 0
        self._serial: serial.Serial | None = None
        self._down = "disconnected"
        self._failures = 0
        self._retry_at = float("-inf")
        self._connected_once = False
        # The current connection, on the port's clock (s): last bytes, last resync, and the
        # bytes discarded since the last good record.
        self._last_data = self._last_resync = float("-inf")
        self._junk = 0

    @property
    def status(self) -> str:
        """One of ``STATUSES``: how the link is now."""
        if self._serial is None:
            return self._down
        now = self.clock()
        if now - self._last_data > self.config.stale_after_s:
            return "stale"
        if now - self._last_resync < self.config.resync_hold_s:
            return "resyncing"
        return "ok"

    @property
    def counters(self) -> dict[str, int]:
        """Records, resyncs, bad bytes, replies (over every connection) and reconnects."""
        return dataclasses.asdict(self.parser.counters) | {"reconnects": self.reconnects}

    def fileno(self) -> int | None:
        """The open port's file descriptor (for a node's poller, e.g. ``zmq.Poller``), or None.

        It changes on every reconnect: register it again when it differs. When it is
        readable, ``poll(0)`` returns at once with what arrived.
        """
        return None if self._serial is None else self._serial.fileno()

    def connect(self) -> None:
        """Open the port, stop streaming, configure the device, check it answers, start it.

        Raises
        ------
        BaudMismatchError, NoReplyError, DeviceError, TrackerError
            With the port path and the reason; the port is closed again.
        """
        cfg = self.config
        self.close()
        try:
            # pyserial's default framing is 8N1, the one binary output needs.
            port = self._serial = serial.Serial(
                cfg.path, cfg.baud, timeout=0, rtscts=cfg.rtscts, dsrdtr=cfg.dsrdtr, xonxoff=cfg.xonxoff
            )
            port.write(protocol.CONTINUOUS_OFF)
            self._read_until_quiet()
            if cfg.reset:
                port.write(protocol.RESET)
                time.sleep(cfg.reset_wait_s)
                self._read_until_quiet()
            port.reset_input_buffer()
            port.write(
                protocol.data_format(cfg.binary)
                + protocol.units(cfg.centimetres)
                + protocol.output_list(self.layout.items)
                + protocol.STATUS
            )
            self._check_reply()
            self.parser.reset()
            port.write(protocol.CONTINUOUS_ON)
        except (serial.SerialException, OSError) as e:
            self.close()
            raise TrackerError(f"{cfg.path}: cannot use the port: {e}") from None
        except TrackerError:
            self.close()
            raise
        self._last_data, self._last_resync, self._junk = self.clock(), float("-inf"), 0
        self.reconnects += self._connected_once
        self._connected_once = True
        self.error = None

    def close(self) -> None:
        """Close the port (safe to call at any time)."""
        with contextlib.suppress(serial.SerialException, OSError):
            if self._serial is not None:
                self._serial.close()
        self._serial = None

    def _read_until_quiet(self) -> None:
        """Drop what arrives until the line is quiet for ``quiet_s`` (at most ``drain_s``)."""
        end = time.monotonic() + self.config.drain_s
        while time.monotonic() < end and self._read(self.config.quiet_s):
            pass

    def _read(self, timeout_s: float) -> bytes:
        assert self._serial is not None  # open
        ready, _, _ = select.select([self._serial.fileno()], [], [], max(0.0, timeout_s))
        return self._serial.read(max(1, self._serial.in_waiting)) if ready else b""

    def _check_reply(self) -> None:
        """Wait for the ``S`` reply; configuration errors come before it."""
        cfg, got = self.config, bytearray()
        end = time.monotonic() + cfg.reply_timeout_s
        while time.monotonic() < end:
            got += self._read(end - time.monotonic())
            for line in bytes(got).split(b"\n")[:-1]:
                if b"ERROR" in line:
                    raise DeviceError(
                        f"{cfg.path}: the device rejected the configuration: {line.strip().decode('ascii', 'replace')}"
                    )
                with contextlib.suppress(ValueError):
                    protocol.parse_status_reply(line + b"\n")
                    return
        if got:
            raise BaudMismatchError(
                f"{cfg.path}: {len(got)} bytes came back but no valid status reply at "
                f"{cfg.baud} baud 8N1: the device runs at another baud rate or framing "
                "(check its I/O select switches); no poses until it matches"
            )
        raise NoReplyError(
            f"{cfg.path}: no answer to the status command within "
            f"{cfg.reply_timeout_s} s: is the tracker on and connected?"
        )

    def _give_up(self, status: str, reason: str) -> None:
        """Close after a failure; try again after the back-off."""
        self.close()
        self._down, self.error = status, reason
        first, largest = self.config.backoff_s
        self._retry_at = self.clock() + min(largest, first * 2**self._failures)
        self._failures += 1

    def poll(self, timeout_s: float = 0.05) -> list[Sample]:
        """Connect if needed, then return the samples that arrive within ``timeout_s``.

        Never raises for device or line trouble: that shows in ``status`` and ``error``.
        """
        cfg = self.config
        if self._serial is None:
            wait = self._retry_at - self.clock()
            if wait > 0:
                time.sleep(min(wait, timeout_s))
                return []
            try:
                self.connect()
                self._failures = 0
            except BaudMismatchError as e:
                self._give_up("baud-mismatch", str(e))
            except TrackerError as e:
                self._give_up("disconnected", str(e))
            return []
        try:
            data = self._read(timeout_s)
        except (serial.SerialException, OSError) as e:
            self._give_up("disconnected", f"{cfg.path}: port lost: {e}")
            return []
        now, counters = self.clock(), self.parser.counters
        if not data:
            if now - self._last_data > cfg.reconnect_after_s:
                self._give_up("stale", f"{cfg.path}: no data for {now - self._last_data:.1f} s; reconnecting")
            return []
        self._last_data = now
        bad_before, resyncs_before = counters.bad_bytes, counters.resyncs
        samples = self.parser.feed(data, time.monotonic_ns())
        if counters.resyncs != resyncs_before:
            self._last_resync = now
        self._junk = 0 if samples else self._junk + counters.bad_bytes - bad_before
        if self._junk > cfg.junk_limit:
            self._give_up("resyncing", f"{cfg.path}: {self._junk} bytes without a valid record; reconnecting")
        return samples
