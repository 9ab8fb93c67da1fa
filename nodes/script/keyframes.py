"""Keyframed paths of held containers, pure: read and check a script file, interpolate a pose.

A script is a TOML file::

    target = "cup"                 # optional: the container the poses are for ("cup")
    interpolation = "smoothstep"   # optional: "smoothstep" (rest at every keyframe) or "linear"

    [[keyframe]]
    time = 0.0                     # seconds from the start, strictly increasing per target
    position = [0.05, 0.30, 0.0]   # world position of the container frame origin (its base), m
    tilt_deg = [0.0, 0.0, 0.0]     # optional: phi, theta, psi, R = Rz(theta) Rx(phi) Ry(psi)
    target = "tube"                # optional: another held container (default: the one above)

Each target's keyframes make one path (a ``Script``; ``load_scripts`` gives all of them, in
the order their targets first appear). Between keyframes the position moves linearly in the
eased parameter and the orientation turns by slerp in the same parameter, so both arrive
together.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt, slerp

INTERPOLATIONS = ("smoothstep", "linear")
_TOP_KEYS = ("target", "interpolation", "description", "keyframe")
_KEYFRAME_KEYS = ("time", "position", "tilt_deg", "target")


class ScriptError(ValueError):
    """A bad script: names the file, the field (like ``keyframe[2].time``) and the reason."""

    def __init__(self, path: str | Path, field: str, reason: str) -> None:
        self.path, self.field, self.reason = str(path), field, reason
        super().__init__(f"{self.path}: {field}: {reason}")


@dataclass(frozen=True)
class Script:
    """A checked keyframed path.

    Attributes
    ----------
    times : ndarray, shape (n,)
        Keyframe times, seconds, strictly increasing, the first >= 0.
    positions : ndarray, shape (n, 3)
        Container frame origins (world, metres).
    orientations : ndarray, shape (n, 4)
        Unit quaternions [w, x, y, z].
    target : str
        Container name.
    smooth : bool
        Smoothstep easing between keyframes (else linear).
    """

    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    orientations: NDArray[np.float64]
    target: str = "cup"
    smooth: bool = True

    @property
    def duration(self) -> float:
        """Time of the last keyframe, seconds (the loop period)."""
        return float(self.times[-1])

    def at(self, t: float, loop: bool = False) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Pose at script time ``t`` seconds.

        Before the first keyframe the first pose holds; after the last, the last pose holds,
        or with ``loop`` time wraps modulo ``duration``.

        Returns
        -------
        position : ndarray, shape (3,)
            Metres, world.
        orientation : ndarray, shape (4,)
            Unit quaternion [w, x, y, z].
        """
        if loop and self.duration > 0:
            t = math.fmod(t, self.duration) if t >= 0 else 0.0
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        if k < 0:
            return self.positions[0].copy(), self.orientations[0].copy()
        if k >= len(self.times) - 1:
            return self.positions[-1].copy(), self.orientations[-1].copy()
        s = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        if self.smooth:
            s = s * s * (3.0 - 2.0 * s)
        position = (1.0 - s) * self.positions[k] + s * self.positions[k + 1]
        return position, slerp(self.orientations[k], self.orientations[k + 1], s)


def tilt_quaternion(tilt_deg: Any) -> NDArray[np.float64]:
    """Unit quaternion (4,) [w, x, y, z] of a tilt (phi, theta, psi) in degrees."""
    phi, theta, psi = np.radians(np.asarray(tilt_deg, dtype=np.float64))
    return matrix_to_quat(rotation_from_tilt(phi, theta, psi))


def load_script(path: str | Path) -> Script:
    """Read and check a script file of one target; see :func:`load_scripts`.

    Raises
    ------
    ScriptError
        As ``load_scripts``, and for a file that moves several targets.
    """
    scripts = load_scripts(path)
    if len(scripts) > 1:
        names = ", ".join(s.target for s in scripts)
        raise ScriptError(path, "keyframe.target", f"moves several containers ({names}): read it with load_scripts")
    return scripts[0]


def load_scripts(path: str | Path) -> list[Script]:
    """Read and check a script file: one path per target.

    Raises
    ------
    ScriptError
        Naming the file, the field and the reason: unreadable file, bad TOML, unknown keys,
        wrong types, non-finite numbers, times that do not increase strictly.
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScriptError(path, "<file>", f"cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScriptError(path, "<toml>", f"not valid TOML: {exc}") from None
    return scripts_from_dict(data, str(path))


def scripts_from_dict(data: dict, source: str = "<script>") -> list[Script]:
    """Check a parsed script (the TOML as a dict) into one :class:`Script` per target; see
    :func:`load_scripts`."""
    _no_unknown(source, data, _TOP_KEYS, "")
    default = _target(source, "target", data.get("target", "cup"))
    interpolation = data.get("interpolation", "smoothstep")
    if interpolation not in INTERPOLATIONS:
        raise ScriptError(source, "interpolation", f"{interpolation!r} is not one of {', '.join(INTERPOLATIONS)}")
    frames = data.get("keyframe")
    if not isinstance(frames, list) or not frames or not all(isinstance(f, dict) for f in frames):
        raise ScriptError(source, "keyframe", "expected one or more [[keyframe]] tables")
    paths: dict[str, tuple[list, list, list]] = {}  # target -> times, positions, orientations
    for i, frame in enumerate(frames):
        where = f"keyframe[{i}]"
        _no_unknown(source, frame, _KEYFRAME_KEYS, where + ".")
        if "time" not in frame or "position" not in frame:
            missing = "time" if "time" not in frame else "position"
            raise ScriptError(source, f"{where}.{missing}", "missing")
        target = _target(source, f"{where}.target", frame.get("target", default))
        times, positions, orientations = paths.setdefault(target, ([], [], []))
        t = _number(source, f"{where}.time", frame["time"])
        if (times and t <= times[-1]) or t < 0:
            raise ScriptError(
                source,
                f"{where}.time",
                f"{t} s does not come after "
                f"{times[-1] if times else 'the start (0 s)'}"
                f"{f' (the last keyframe of {target})' if times else ''}: times must increase strictly from >= 0",
            )
        times.append(t)
        positions.append(_vec3(source, f"{where}.position", frame["position"]))
        orientations.append(tilt_quaternion(_vec3(source, f"{where}.tilt_deg", frame.get("tilt_deg", [0, 0, 0]))))
    smooth = interpolation == "smoothstep"
    return [Script(np.array(t), np.array(p), np.array(q), name, smooth) for name, (t, p, q) in paths.items()]


def _target(source: str, field: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ScriptError(source, field, f"expected a container name, got {value!r}")
    return value


def _no_unknown(source: str, table: dict, known: tuple[str, ...], prefix: str) -> None:
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ScriptError(source, prefix + unknown[0], f"unknown key (known: {', '.join(known)})")


def _number(source: str, field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScriptError(source, field, f"expected a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ScriptError(source, field, f"{value} is not finite")
    return float(value)


def _vec3(source: str, field: str, value: Any) -> NDArray[np.float64]:
    if not isinstance(value, list) or len(value) != 3:
        raise ScriptError(source, field, f"expected a list of 3 numbers, got {value!r}")
    return np.array([_number(source, f"{field}[{j}]", x) for j, x in enumerate(value)])
