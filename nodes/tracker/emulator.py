"""An ISOTRAK II on a pseudo-terminal: the device model behind a stable serial path.

The emulator owns a pty pair and a symlink to its slave (``device_path``), so a driver opens it
like a serial port with pyserial. A thread answers commands, streams records at the device rate
(never faster than the line's baud/10 bytes per second), and applies faults on request. It reads
the termios settings the host put on the tty: when the host's baud, parity or framing differ
from the emulated device's switches, it sends garbled bytes and ignores commands, as a real line
with framing errors would. ``unplug`` removes the path and hangs up the pty; ``replug`` makes a
fresh pty behind the same path. Every record written is kept in ``sent`` with its exact pose,
and every chunk the host wrote in ``received``.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import random
import select
import shutil
import tempfile
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .device import DeviceConfig, IsotrakDevice, Truth
from .motion import MotionPath, load_path

_SPEEDS = {
    getattr(termios, f"B{b}"): b
    for b in (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
    if hasattr(termios, f"B{b}")
}
_BITS = {termios.CS5: 5, termios.CS6: 6, termios.CS7: 7, termios.CS8: 8}


@dataclass(frozen=True)
class SentRecord:
    """One record as written to the line.

    Attributes
    ----------
    t_ns : int
        ``time.monotonic_ns()`` just before its bytes were written (all at once: a pty has
        no line delay).
    truth : Truth
        The exact pose it encodes.
    wire : bytes
        The bytes the device meant to send.
    intact : bool
        False when a fault touched it (cut, garbage inside, stray high bit, NaN, garbled line).
    """

    t_ns: int
    truth: Truth
    wire: bytes
    intact: bool


class Emulator:
    """An emulated ISOTRAK II on a pty.

    Parameters
    ----------
    path : MotionPath or str, default: "sweep"
        A motion path, a built-in path name or a ``.toml``/``.csv`` keyframe file.
    config : DeviceConfig
    baud : int, default: 115200
        The device's "DIP switch" baud rate (8N1 is fixed).
    link : str or Path, optional
        Where to put the stable device path (a symlink to the current pty slave); default a
        fresh temporary directory, removed by ``stop``.
    seed : int, default: 0
        Seed of the garbage generator.
    """

    def __init__(
        self,
        path: MotionPath | str = "sweep",
        config: DeviceConfig | None = None,
        baud: int = 115200,
        link: str | Path | None = None,
        seed: int = 0,
    ) -> None:
        self.device = IsotrakDevice(load_path(path) if isinstance(path, str) else path, config or DeviceConfig())
        self.baud = baud
        self._own_dir = None if link else tempfile.mkdtemp(prefix="isotrak-")
        self.device_path = os.path.join(self._own_dir, "ttyISOTRAK") if self._own_dir else str(link)
        self.sent: deque[SentRecord] = deque(maxlen=200_000)
        self.received: deque[tuple[int, bytes]] = deque(maxlen=10_000)  # (t_ns, host bytes)
        self.garbled_bytes = 0
        self._rng = random.Random(seed)
        self._faults: deque[tuple[str, object]] = deque()
        self._stall_until = 0.0
        self._requests: deque[tuple[Callable[[], None], threading.Event]] = deque()
        self._t0 = time.monotonic()
        self._next_record = 0.0
        self._line_free = 0.0
        self._station_turn = 0
        self._master = self._slave = -1
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._plug()

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> Emulator:
        """Start the device thread; returns self."""
        self._thread = threading.Thread(target=self._run, name="isotrak-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread, close the pty and remove the device path (once; then a no-op)."""
        if self._stop.is_set():
            return
        self._stop.set()
        os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout)
        self._unplug()
        for fd in (self._wake_r, self._wake_w):
            os.close(fd)
        if self._own_dir:
            shutil.rmtree(self._own_dir, ignore_errors=True)

    def now(self) -> float:
        """Device time (s since the emulator was made): the motion path's clock."""
        return time.monotonic() - self._t0

    # -- fault switches (thread-safe: each takes effect on the next records) ----------------
    def inject_garbage(self, n: int, inside: bool = False) -> None:
        """Send ``n`` random bytes before the next record, or inside it (cutting it in two)."""
        self._faults.append(("garbage-inside" if inside else "garbage", n))

    def cut_next(self, keep: int) -> None:
        """Send only the first ``keep`` bytes of the next record (a partial record)."""
        self._faults.append(("cut", keep))

    def drop_bytes_next(self, n: int) -> None:
        """Lose ``n`` bytes from the middle of the next record."""
        self._faults.append(("drop", n))

    def stray_high_bit_next(self) -> None:
        """Set bit 7 on one byte (not the first) of the next record."""
        self._faults.append(("high-bit", None))

    def nan_next(self, n: int = 1) -> None:
        """Make the next ``n`` records carry NaN positions (in binary, no effect: counts are
        integers)."""
        self._faults.extend([("nan", None)] * n)

    def stall(self, seconds: float) -> None:
        """Send nothing for ``seconds`` while staying connected (for watchdog tests)."""
        self._stall_until = self.now() + seconds

    def unplug(self) -> None:
        """Remove the device path and hang up the pty: the host's reads fail."""
        self._in_thread(self._unplug)

    def replug(self, baud: int | None = None) -> None:
        """A fresh pty behind the same device path (with a new baud switch, if given)."""
        self._in_thread(self._replug, baud)

    def host_line(self) -> dict[str, Any] | None:
        """The host's termios settings: baud (None if non-standard), bits, parity, rtscts."""
        if self._slave < 0:
            return None
        cflag, ispeed, ospeed = (termios.tcgetattr(self._slave)[k] for k in (2, 4, 5))
        return {
            "baud": _SPEEDS.get(ospeed) if ispeed == ospeed else None,
            "bits": _BITS[cflag & termios.CSIZE],
            "parity": bool(cflag & termios.PARENB),
            "two_stop": bool(cflag & termios.CSTOPB),
            "rtscts": bool(cflag & getattr(termios, "CRTSCTS", 0)),
        }

    def line_matches(self) -> bool:
        """True when the host's line settings are those of the device (baud, 8N1)."""
        line = self.host_line()
        device = (self.baud, 8, False, False)
        return line is not None and (line["baud"], line["bits"], line["parity"], line["two_stop"]) == device

    # -- pty ---------------------------------------------------------------------------------
    def _plug(self) -> None:
        self._master, self._slave = os.openpty()
        # A fresh slave is canonical with echo: it would echo our output back as commands.
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        tmp = self.device_path + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(self._slave), tmp)
        os.replace(tmp, self.device_path)

    def _unplug(self) -> None:
        if os.path.lexists(self.device_path):
            os.unlink(self.device_path)
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def _replug(self, baud: int | None) -> None:
        self._unplug()
        self.baud = baud or self.baud
        self._plug()

    def _in_thread(self, action: Callable[..., None], *args: object, timeout: float = 2.0) -> None:
        """Run ``action(*args)`` on the device thread, between its reads (at once if it is not running)."""
        if self._thread is None or not self._thread.is_alive():
            action(*args)
            return
        done = threading.Event()
        self._requests.append((functools.partial(action, *args), done))
        os.write(self._wake_w, b"x")
        if not done.wait(timeout):
            raise TimeoutError(f"emulator: {action.__name__.strip('_')} not done within {timeout} s")

    # -- the device loop ---------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            while self._requests:
                action, done = self._requests.popleft()
                action()
                done.set()
            t = self.now()
            wait = max(0.0, min(self._next_record - t, 0.05)) if self._streaming(t) else 0.05
            fds = [self._wake_r] + ([self._master] if self._master >= 0 else [])
            readable, _, _ = select.select(fds, [], [], wait)
            if self._wake_r in readable:
                os.read(self._wake_r, 64)
            if self._master in readable:
                self._on_input()
            t = self.now()
            if self._streaming(t) and t >= self._next_record:
                self._stream(t)

    def _streaming(self, t: float) -> bool:
        dev = self.device
        return (
            self._master >= 0
            and dev.settings.continuous
            and not dev.settings.suspended
            and not dev.busy(t)
            and t >= self._stall_until
            and bool(dev.stations)
        )

    def _on_input(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except OSError:  # no host has the slave open
            return
        self.received.append((time.monotonic_ns(), data))
        if not self.line_matches():
            # Framing errors: the device sees noise; assume it answers with an error record,
            # which the host receives garbled too (invented, but it is what makes a mismatch
            # visible when the device is not streaming).
            self._write_garbled(b"2 EERROR\r\n")
            return
        for wire, truth in self.device.receive(data, self.now()):
            self._send(wire, truth)

    def _stream(self, t: float) -> None:
        stations = self.device.stations
        station = stations[self._station_turn % len(stations)]
        self._station_turn += 1
        self._send(*self.device.record(station, t))
        period = 1.0 / self.device.config.update_hz
        # Device rate, unless the line is slower: then records wait for the line.
        self._next_record = max(self._next_record + period, t, self._line_free)

    def _send(self, wire: bytes, truth: Truth | None) -> None:
        if truth is None:
            self._write(wire)
            return
        nan = False
        if self._faults and self._faults[0][0] == "nan":
            self._faults.popleft()
            nan = not self.device.settings.binary  # binary counts cannot be NaN
        if nan:
            truth = dataclasses.replace(truth, position_cm=truth.position_cm * float("nan"))
            wire = self.device.record(truth.station, self.now(), truth)[0]
        prefix, body = b"", wire
        while self._faults and self._faults[0][0] != "nan":
            kind, arg = self._faults.popleft()
            prefix, body = self._apply(kind, arg, prefix, body)
        clean = self.line_matches()
        # Logged before the write, so a host never sees a record that ``sent`` lacks.
        intact = clean and body == wire and not nan
        self.sent.append(SentRecord(time.monotonic_ns(), truth, wire, intact))
        if clean:
            self._write(prefix + body)
        else:
            self._write_garbled(prefix + body)

    def _apply(self, kind: str, arg, prefix: bytes, body: bytes) -> tuple[bytes, bytes]:
        """One fault on the record ``body`` (or garbage before it, in ``prefix``)."""
        rng = self._rng
        if kind == "garbage":
            return prefix + self._rng.randbytes(arg), body
        if len(body) < 2:
            return prefix, body
        k = rng.randrange(1, len(body))
        if kind == "garbage-inside":
            return prefix, body[:k] + self._rng.randbytes(arg) + body[k:]
        if kind == "cut":
            return prefix, body[:arg]
        if kind == "drop":
            return prefix, body[:k] + body[k + arg :]
        return prefix, body[:k] + bytes([body[k] | 0x80]) + body[k + 1 :]  # "high-bit"

    def _write_garbled(self, data: bytes) -> None:
        line = self.host_line()
        ratio = (line["baud"] or self.baud) / self.baud if line else 1.0
        # A receiver at the wrong rate sees about ratio bytes per byte sent, all noise.
        n = max(1, round(len(data) * ratio))
        self.garbled_bytes += n
        self._write(self._rng.randbytes(n))

    def _write(self, data: bytes) -> None:
        t = self.now()
        self._line_free = max(t, self._line_free) + 10.0 * len(data) / self.baud
        view = memoryview(data)
        while view and self._master >= 0:
            try:
                view = view[os.write(self._master, view) :]
            except (BlockingIOError, OSError):
                return  # nobody reading, or the pty is full: a serial line drops it too
