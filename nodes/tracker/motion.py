"""Motion paths for the tracker emulator, pure: built-in paths and keyframe files (TOML, CSV).

A path gives, for a time t (s), the receiver's position (cm, device frame), Euler angles
(azimuth, elevation, roll, degrees) and stylus button. Keyframes interpolate position linearly
and orientation by slerp, so the emulator's truth is well defined between keyframes.
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from liquidlab.nodes.world.rotation import euler_to_quat, matrix_to_euler, quat_to_matrix, slerp

Pose = tuple[NDArray[np.float64], NDArray[np.float64], int]


class MotionPathError(ValueError):
    """A motion path file that cannot be used, with the file, the field and why."""


class MotionPath(Protocol):
    def at(self, t: float) -> Pose:
        """(position_cm (3,), euler_deg (3,), button) at time t (s)."""
        ...


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class Sweep:
    """Built-in path ``sweep``: smooth motion through the hard cases of the Euler angles.

    Azimuth turns steadily (wrapping at +-180), elevation swings to +-89.5 degrees, roll to
    +-170, and the position covers about 40 x 30 x 10 cm; the button toggles every 1.5 s.
    """

    def at(self, t: float) -> Pose:
        position = np.array([30 + 20 * math.sin(0.7 * t), 15 * math.sin(1.1 * t), 10 + 5 * math.sin(0.5 * t)])
        euler = np.array([_wrap_deg(100.0 * t - 170.0), 89.5 * math.sin(0.9 * t), 170.0 * math.sin(0.6 * t)])
        return position, euler, int(t % 3.0 >= 1.5)


@dataclass(frozen=True)
class Demo:
    """Built-in path ``demo``: a hand lifting a cup, tilting it to pour, and setting it down."""

    period_s: float = 8.0

    def at(self, t: float) -> Pose:
        s = (t % self.period_s) / self.period_s
        lift = math.sin(math.pi * s) ** 2
        position = np.array([35.0 + 10.0 * lift, 5.0 * math.sin(2 * math.pi * s), -15.0 * lift])
        tilt = 70.0 * max(0.0, math.sin(2 * math.pi * (s - 0.25))) ** 2
        return position, np.array([10.0 * math.sin(2 * math.pi * s), 0.0, tilt]), 0


@dataclass(frozen=True)
class Still:
    """Built-in path ``still``: the receiver at rest at (30, 0, 10) cm with zero angles."""

    def at(self, t: float) -> Pose:
        return np.array([30.0, 0.0, 10.0]), np.zeros(3), 0


BUILTIN: dict[str, MotionPath] = {"sweep": Sweep(), "demo": Demo(), "still": Still()}


@dataclass(frozen=True)
class Keyframes:
    """A keyframed path, looping after the last keyframe.

    Parameters
    ----------
    times : ndarray, shape (n,)
        Strictly increasing, seconds, starting at 0.
    positions_cm : ndarray, shape (n, 3)
    quaternions : ndarray, shape (n, 4)
        Orientation [w, x, y, z] of each keyframe.
    buttons : ndarray, shape (n,)
        Button state held from each keyframe to the next.
    """

    times: NDArray[np.float64]
    positions_cm: NDArray[np.float64]
    quaternions: NDArray[np.float64]
    buttons: NDArray[np.int64]

    def at(self, t: float) -> Pose:
        if len(self.times) == 1:
            q0 = self.quaternions[0]
            return self.positions_cm[0].copy(), matrix_to_euler(quat_to_matrix(q0)), int(self.buttons[0])
        t = t % self.times[-1]
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        s = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        p = (1 - s) * self.positions_cm[k] + s * self.positions_cm[k + 1]
        q = slerp(self.quaternions[k], self.quaternions[k + 1], s)
        return p, matrix_to_euler(quat_to_matrix(q)), int(self.buttons[k])


_KEYS = ("t", "position_cm", "euler_deg")  # and "button", 0 if left out


def _rows_from_toml(path: Path) -> list[dict]:
    doc = tomllib.loads(path.read_text())
    unknown = set(doc) - {"keyframe"}
    if unknown:
        raise MotionPathError(f"{path}: unknown table(s) {sorted(unknown)}; expected [[keyframe]]")
    rows = doc.get("keyframe", [])
    for i, kf in enumerate(rows):
        extra = set(kf) - {*_KEYS, "button"}
        if extra:
            raise MotionPathError(f"{path}: keyframe {i}: unknown key(s) {sorted(extra)}")
        missing = [k for k in _KEYS if k not in kf]
        if missing:
            raise MotionPathError(f"{path}: keyframe {i}: missing key {missing[0]}")
    return rows


_CSV_COLUMNS = ("t", "x", "y", "z", "azimuth", "elevation", "roll")


def _rows_from_csv(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in _CSV_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise MotionPathError(f"{path}: missing column(s) {missing}; need {list(_CSV_COLUMNS)}")
        try:
            return [
                {
                    "t": float(r["t"]),
                    "position_cm": [float(r[c]) for c in "xyz"],
                    "euler_deg": [float(r[c]) for c in ("azimuth", "elevation", "roll")],
                    "button": int(r.get("button") or 0),
                }
                for r in reader
            ]
        except ValueError as e:
            raise MotionPathError(f"{path}: line {reader.line_num}: {e}") from None


def load_path(spec: str | Path) -> MotionPath:
    """A built-in path by name (``sweep``, ``demo``, ``still``), or a ``.toml``/``.csv`` file.

    Raises
    ------
    MotionPathError
        If the name is unknown or the file is unreadable, malformed or not increasing in time.
    """
    if str(spec) in BUILTIN:
        return BUILTIN[str(spec)]
    path = Path(spec)
    if path.suffix not in (".toml", ".csv"):
        raise MotionPathError(f"{path}: not a built-in path {sorted(BUILTIN)} nor a .toml/.csv file")
    try:
        rows = _rows_from_toml(path) if path.suffix == ".toml" else _rows_from_csv(path)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise MotionPathError(f"{path}: {e}") from None
    return _keyframes(path, rows)


def _keyframes(path: Path, rows: list[dict]) -> Keyframes:
    if not rows:
        raise MotionPathError(f"{path}: no keyframes")
    try:
        times = np.array([r["t"] for r in rows], dtype=float)
        pos = np.array([r["position_cm"] for r in rows], dtype=float)
        eul = np.array([r["euler_deg"] for r in rows], dtype=float)
        buttons = np.array([int(r.get("button", 0)) for r in rows])
    except (TypeError, ValueError) as e:
        raise MotionPathError(f"{path}: keyframe values: {e}") from None
    if pos.shape != (len(rows), 3) or eul.shape != (len(rows), 3):
        raise MotionPathError(f"{path}: position_cm and euler_deg need 3 numbers per keyframe")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(pos)) and np.all(np.isfinite(eul))):
        raise MotionPathError(f"{path}: keyframe values must be finite")
    if times[0] != 0 or np.any(np.diff(times) <= 0):
        raise MotionPathError(f"{path}: field t: must start at 0 and increase strictly")
    return Keyframes(times, pos, np.array([euler_to_quat(e) for e in eul]), buttons)
