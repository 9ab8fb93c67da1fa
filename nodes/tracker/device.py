"""A model of the ISOTRAK II firmware, pure: commands in, records and replies out.

This is the part of the emulator that knows the protocol (isotrak2-protocol.md, section 10,
"Command handling" and "Records"); ``emulator.py`` adds the pseudo-terminal, the timing and
the faults. Behaviour the reference marks UNCONFIRMED or invented is a ``DeviceConfig`` field
with the documented default.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from liquidlab.nodes.world.rotation import euler_to_matrix, matrix_to_euler, matrix_to_quat

from .motion import MotionPath
from .records import ITEMS, Layout, encode_record

_SINGLE = set(b"PCcFfUuS\x19\x13\x11YEei\x04\x05")
_PARAMETRIC = set(b"OARBbHxvlIN")
_NUMBER = re.compile(rb"\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*")


@dataclass(frozen=True)
class DeviceConfig:
    """Emulated device parameters; the defaults of UNCONFIRMED facts are marked.

    Attributes
    ----------
    stations : tuple of int
        Receivers plugged in (1 and/or 2).
    update_hz : float
        Records per second in continuous mode, shared by the stations (UNCONFIRMED: 60).
    reset_busy_s : float
        Time after Ctrl-Y during which nothing is sent and input is dropped (invented: 3 s).
    streaming_at_powerup : bool
        Continuous output already on at power-up (a saved configuration; default off).
    station2_offset_cm : tuple of float
        Station 2 follows the same path, shifted by this much.
    version : str
        Firmware version in the (invented) status record.
    stylus : bool
        A stylus on station 1: its status byte is ``'@'`` (pressed) or ``'*'`` (released).
    items : tuple of int
        Output-list items the firmware accepts (0-4 and 11 are well attested, 5-7 less so);
        ``O`` with any other item gets an error record.
    euler_full_scale_deg : float
        Binary Euler angle at 32768 counts (UNCONFIRMED: 180).
    hemisphere_flip : bool
        Model the hemisphere ambiguity: positions on the far side of the ``H`` vector
        (default +X) are reported mirrored. Off by default.
    """

    stations: tuple[int, ...] = (1,)
    update_hz: float = 60.0
    reset_busy_s: float = 3.0
    streaming_at_powerup: bool = False
    station2_offset_cm: tuple[float, float, float] = (0.0, 20.0, 0.0)
    version: str = "2.00"
    stylus: bool = True
    items: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7, 11)
    euler_full_scale_deg: float = 180.0
    hemisphere_flip: bool = False


@dataclass(frozen=True)
class Truth:
    """The exact pose behind one record, before quantisation.

    Attributes
    ----------
    station : int
    position_cm : ndarray, shape (3,)
        After alignment, in cm whatever the unit mode.
    euler_deg : ndarray, shape (3,)
        After boresight; azimuth, elevation, roll.
    quaternion : ndarray, shape (4,)
        [w, x, y, z], w >= 0, of the same rotation.
    button : int
    """

    station: int
    position_cm: NDArray[np.float64]
    euler_deg: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    button: int


@dataclass
class Settings:
    """What the host has configured; a new instance is the power-up state."""

    items: tuple[int, ...] = (2, 4, 1)
    binary: bool = False
    inches: bool = True
    continuous: bool = False
    suspended: bool = False
    active: dict[int, bool] = field(default_factory=lambda: {1: True, 2: True})
    boresight: dict[int, NDArray[np.float64]] = field(default_factory=dict)
    alignment: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=dict)
    hemisphere: dict[int, tuple[float, ...]] = field(default_factory=dict)
    position_filter: tuple[float, ...] = (0.2, 0.2, 0.8, 0.95)
    attitude_filter: tuple[float, ...] = (0.2, 0.2, 0.8, 0.95)


class IsotrakDevice:
    """The firmware: ``receive`` handles host bytes, ``record`` makes one station's record.

    Parameters
    ----------
    path : MotionPath
        Where station 1's receiver is at each time.
    config : DeviceConfig
    """

    def __init__(self, path: MotionPath, config: DeviceConfig = DeviceConfig()) -> None:
        self.path, self.config = path, config
        self.settings = Settings(continuous=config.streaming_at_powerup)
        self.busy_until = 0.0
        self._pending = bytearray()  # a parameter command waiting for its CR
        self._last_position: dict[int, NDArray[np.float64]] = {}

    @property
    def stations(self) -> list[int]:
        """Active stations that have a receiver plugged in, station 1 first."""
        return [s for s in sorted(self.config.stations) if self.settings.active.get(s, False)]

    def busy(self, t: float) -> bool:
        """True while a Ctrl-Y reset is in progress."""
        return t < self.busy_until

    def receive(self, data: bytes, t: float) -> list[tuple[bytes, Truth | None]]:
        """Handle bytes from the host at device time t (s); return what to send, in order."""
        out: list[tuple[bytes, Truth | None]] = []
        for byte in data:
            if self.busy(t):
                break  # a resetting device drops its input
            if self._pending:
                if byte == 0x0D:
                    reply = self._parametric(bytes(self._pending), t)
                    self._pending.clear()
                    if reply:
                        out.append((reply, None))
                elif byte != 0x0A:
                    self._pending.append(byte)
            elif byte in _PARAMETRIC:
                self._pending.append(byte)
            elif byte in _SINGLE:
                out += self._single(byte, t)
            elif byte not in b"\r\n ":
                out.append((_error(bytes([byte]), -99), None))
        return out

    def _single(self, byte: int, t: float) -> list[tuple[bytes, Truth | None]]:
        s = self.settings
        match bytes([byte]):
            case b"P":
                return [self.record(st, t) for st in self.stations]
            case b"C" | b"c":
                s.continuous = byte == ord("C")
            case b"F" | b"f":
                s.binary = byte == ord("f")
            case b"U" | b"u":
                s.inches = byte == ord("U")
            case b"S":
                return [(self.status_record(), None)]
            case b"\x19":
                self.settings = Settings()
                self.busy_until = t + self.config.reset_busy_s
            case b"\x13" | b"\x11":
                s.suspended = byte == 0x13
        return []  # Y E e i ^D ^E: digitizer modes, accepted as no-ops

    def _parametric(self, command: bytes, t: float) -> bytes | None:
        """Handle a command with parameters (without its CR); return its text reply, if any."""
        letter, body = command[:1], command[1:]
        fields = body.split(b",") if body.strip() else []
        if not all(f == b"" or _NUMBER.fullmatch(f) for f in fields):
            return _error(command, -2)
        nums = [float(f) if f else None for f in fields]
        s = self.settings
        if letter == b"O":
            if not nums:
                return b"2 O" + b",".join(b"%d" % i for i in s.items) + b"\r\n"
            items = tuple(int(n) for n in nums if n is not None)
            # 8-10 are raw data, for factory use
            if len(items) < len(nums) or not set(items) <= set(self.config.items) & ITEMS.keys():
                return _error(command, -3)
            s.items = items
            return None
        if letter in (b"x", b"v"):
            name = "position_filter" if letter == b"x" else "attitude_filter"
            if not nums:
                return b"2 " + letter + b"".join(b"%7.3f" % v for v in getattr(s, name)) + b"\r\n"
            if len(nums) != 4 or None in nums:
                return _error(command, -1)
            setattr(s, name, tuple(nums))
            return None
        if letter in (b"I", b"N"):
            return None  # increment and tip offsets: accepted, not modelled
        if letter == b"l" and not nums:  # 7 bytes, as the Java driver expects
            return b"21l" + b"".join(b"%d" % s.active.get(k, False) for k in (1, 2)) + b"\r\n"
        station, args = (int(nums[0]) if nums and nums[0] is not None else 0), nums[1:]
        if station not in (1, 2):
            return _error(command, -3)
        if letter == b"l":
            if not args or args[0] is None:
                return b"2%dl%d\r\n" % (station, s.active.get(station, False))
            s.active[station] = bool(args[0])
        elif letter == b"B":
            s.boresight[station] = self._aligned(station, t)[1]
        elif letter == b"b":
            s.boresight.pop(station, None)
        elif letter == b"R":
            s.alignment.pop(station, None)
        elif letter == b"H":
            s.hemisphere[station] = tuple(a or 0.0 for a in args)
        elif letter == b"A":
            return self._alignment_command(station, args, command)
        return None

    def _alignment_command(self, station: int, args: list, command: bytes) -> bytes | None:
        origin, axes = self.settings.alignment.get(station, (np.zeros(3), np.eye(3)))
        if not args:
            pts = np.concatenate([origin, origin + 200 * axes[:, 0], origin + 200 * axes[:, 1]])
            return b"2%dA" % station + b"".join(b"%7.2f" % v for v in pts) + b"\r\n"
        if len(args) != 9 or None in args:
            return _error(command, -1)
        o, px, py = (np.array(args[k : k + 3]) for k in (0, 3, 6))
        x = px - o
        y = (py - o) - ((py - o) @ x) / (x @ x) * x
        if np.linalg.norm(x) < 1e-6 or np.linalg.norm(y) < 1e-6:
            return _error(command, -3)
        x, y = x / np.linalg.norm(x), y / np.linalg.norm(y)
        # Incremental, as on FASTRAK: the new frame is given in the current aligned frame.
        self.settings.alignment[station] = (origin + axes @ o, axes @ np.column_stack([x, y, np.cross(x, y)]))
        return None

    def _aligned(self, station: int, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Receiver position (cm) and rotation in the alignment frame, before boresight."""
        position, euler, _ = self.path.at(t)
        if station == 2:
            position = position + np.asarray(self.config.station2_offset_cm)
        origin, axes = self.settings.alignment.get(station, (np.zeros(3), np.eye(3)))
        return axes.T @ (position - origin), axes.T @ euler_to_matrix(euler)

    def truth(self, station: int, t: float) -> Truth:
        """The exact pose station ``station`` reports at device time t (s)."""
        position, rotation = self._aligned(station, t)
        if self.config.hemisphere_flip:
            # The magnetic solution is symmetric: outside the chosen hemisphere the device
            # reports the mirror position (orientation left alone: its effect is unknown).
            h = np.asarray(self.settings.hemisphere.get(station, (1.0, 0.0, 0.0)), dtype=float)
            if position @ h < 0:
                position = -position
        bore = self.settings.boresight.get(station)
        if bore is not None:
            rotation = bore.T @ rotation
        _, _, button = self.path.at(t)
        return Truth(
            station, position, matrix_to_euler(rotation), matrix_to_quat(rotation), button if station == 1 else 0
        )

    def record(self, station: int, t: float, truth: Truth | None = None) -> tuple[bytes, Truth]:
        """Encode station's record at time t (or for a given truth) with the current settings."""
        truth = self.truth(station, t) if truth is None else truth
        p, r = truth.position_cm, euler_to_matrix(truth.euler_deg)
        last = self._last_position.get(station, p)
        if np.all(np.isfinite(p)):  # a NaN fault must not spoil item 3 later
            self._last_position[station] = p
        values = {2: p, 3: p - last, 4: truth.euler_deg, 5: r[0], 6: r[1], 7: r[2], 11: truth.quaternion}
        s = self.settings
        status = (b"@" if truth.button else b"*") if station == 1 and self.config.stylus else b" "
        layout = Layout(s.items, s.binary, self.config.euler_full_scale_deg)
        return encode_record(layout, station, status, values, s.inches), truth

    def status_record(self) -> bytes:
        """The (invented) ``S`` reply: 21S, 3 hex flags, blanks, version, name, CR LF."""
        s = self.settings
        flags = int(s.binary) | int(not s.inches) << 1 | int(s.continuous) << 3
        return b"21S%03X    %-6s  ISOTRAK II emulator\r\n" % (flags, self.config.version.encode())


def _error(command: bytes, code: int) -> bytes:
    """The (invented) error record: ``2 E`` then ``ERROR`` in columns 4-8, the input, the code."""
    return b"2 EERROR %r %d\r\n" % (command, code)
