"""Pointer to pose, pure: how window pointer events move and tilt the held container.

The renderer orbits its camera with the right and middle buttons and zooms with Ctrl+wheel
(nodes/render/controls.py), so the container takes the rest:

- left drag: move in the horizontal plane, following the pointer on screen: right on screen
  is the camera's right, down on screen is towards the camera (both levelled). With no view
  known, screen x is world +x and screen y (down) is world +z, a camera on +z looking at -z.
- Shift + left drag: tilt: right on screen swings the mouth to the screen's right, down swings
  it towards the camera.
- wheel: raise (away from the user) or lower; Shift + wheel: tilt to pour, mouth to the right.
- keys: "r" puts the container back where the scene has it; "u" stands it upright.
- with several held containers, a left click on one picks it (``pick``): the nearest whose
  centre lies within ``PICK_FRACTION`` of the window's height of the pointer on screen.

The container frame origin (its base) stays inside a box; the tilt from upright is at most
``max_tilt_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from liquidlab.nodes.world.checks import comma_vector
from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt

SHIFT = frozenset({"left_shift", "right_shift"})
CTRL = frozenset({"left_control", "right_control"})
LEFT = 1  # button bit of glfw's left button
PICK_FRACTION = 0.15  # a click picks a container whose centre is this near, in window heights


def parse_box(text: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``"x0,y0,z0,x1,y1,z1"`` (metres) to the box's low and high corners, each shape (3,).

    Raises
    ------
    ValueError
        Naming the parameter ``box`` and why: not six finite numbers, or a low corner above
        the high one.
    """
    values = comma_vector(text, "x0,y0,z0,x1,y1,z1", "parameter 'box'")
    lo, hi = values[:3], values[3:]
    if np.any(lo > hi):
        raise ValueError(f"parameter 'box': {text!r}: the low corner is above the high one")
    return lo, hi


@dataclass
class PointerMapping:
    """The held container's pose, driven by pointer messages.

    Parameters
    ----------
    home_position : array_like, shape (3,)
        Base position (m, world) that ``r`` returns to; the start.
    home_tilt_deg : array_like, shape (3,)
        Tilt (phi, theta, psi) in degrees of the home pose.
    box_lo, box_hi : array_like, shape (3,)
        Corners of the box the base stays in (m, world).
    metres_per_px : float
        Drag scale while no view is known (then the view's scale at its target is used).
    wheel_step_m : float
        Rise per wheel step.
    tilt_deg_per_px, tilt_deg_per_step : float
        Tilt per pixel dragged with Shift, per wheel step with Shift.
    max_tilt_deg : float
        Largest angle between the container's axis and world up.
    """

    home_position: ArrayLike
    home_tilt_deg: ArrayLike
    box_lo: ArrayLike
    box_hi: ArrayLike
    metres_per_px: float = 0.001
    wheel_step_m: float = 0.01
    tilt_deg_per_px: float = 0.5
    tilt_deg_per_step: float = 5.0
    max_tilt_deg: float = 150.0
    right: NDArray[np.float64] = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    towards: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        self.box_lo, self.box_hi = np.asarray(self.box_lo, float), np.asarray(self.box_hi, float)
        self.home_position = np.clip(np.asarray(self.home_position, float), self.box_lo, self.box_hi)
        phi, theta, psi = np.radians(np.asarray(self.home_tilt_deg, float))
        self.home_rotation = rotation_from_tilt(phi, theta, psi)
        self.position, self.rotation = self.home_position.copy(), self.home_rotation.copy()
        self._last: tuple[float, float, int] | None = None
        self._keys: frozenset[str] = frozenset()

    def centre(self, centre_b: ArrayLike) -> NDArray[np.float64]:
        """The world position (3,) m of the body-frame point ``centre_b`` at the current pose."""
        return self.position + self.rotation @ np.asarray(centre_b, float)

    def release(self) -> None:
        """Forget the last pointer message: the next one starts no drag (a newly picked
        container does not jump by the pointer's travel since it was last moved)."""
        self._last = None

    def pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(position (3,) m, orientation (4,) unit quaternion [w, x, y, z])."""
        return self.position.copy(), matrix_to_quat(self.rotation)

    def set_view(self, eye: ArrayLike, target: ArrayLike, fov_deg: float, height_px: int) -> None:
        """Follow the camera: levelled screen axes, and metres per pixel at the view's target."""
        eye, target = np.asarray(eye, float), np.asarray(target, float)
        towards = eye - target
        towards[1] = 0.0
        norm = float(np.linalg.norm(towards))
        if norm > 1e-9:  # looking straight down keeps the last levelled axes
            self.towards = towards / norm
            self.right = np.cross([0.0, 1.0, 0.0], self.towards)
        distance = float(np.linalg.norm(eye - target))
        if distance > 0 and height_px > 0:
            self.metres_per_px = 2.0 * distance * math.tan(math.radians(fov_deg) / 2) / height_px

    def update(self, x: float, y: float, buttons: int, wheel: float, keys: list[str]) -> bool:
        """Apply one pointer message (``wheel``: steps since the previous message).

        Returns
        -------
        bool
            Whether the pose changed.

        Raises
        ------
        ValueError
            If x, y or wheel is not finite (nothing changes).
        """
        if not all(math.isfinite(v) for v in (x, y, wheel)):
            raise ValueError(f"pointer x={x}, y={y}, wheel={wheel}: not finite")
        before = (self.position.copy(), self.rotation.copy())
        keys_now = frozenset(keys)
        pressed, self._keys = keys_now - self._keys, keys_now
        shift = bool(keys_now & SHIFT)
        if self._last is not None and buttons & LEFT and self._last[2] & LEFT:
            dx, dy = x - self._last[0], y - self._last[1]
            if shift:
                self._tilt(-self.towards, math.radians(dx * self.tilt_deg_per_px))
                self._tilt(self.right, math.radians(dy * self.tilt_deg_per_px))
            else:
                self._move(self.metres_per_px * (dx * self.right + dy * self.towards))
        self._last = (x, y, buttons)
        if wheel and not keys_now & CTRL:  # Ctrl + wheel zooms the camera
            if shift:
                self._tilt(-self.towards, math.radians(wheel * self.tilt_deg_per_step))
            else:
                self._move(np.array([0.0, wheel * self.wheel_step_m, 0.0]))
        if "r" in pressed:
            self.position, self.rotation = np.copy(self.home_position), self.home_rotation.copy()
        elif "u" in pressed:
            self.rotation = np.eye(3)
        return not (np.array_equal(before[0], self.position) and np.array_equal(before[1], self.rotation))

    def _move(self, step: NDArray[np.float64]) -> None:
        self.position = np.clip(self.position + step, self.box_lo, self.box_hi)

    def _tilt(self, axis: NDArray[np.float64], angle: float) -> None:
        """Turn about a world axis; a turn past ``max_tilt_deg`` from upright is not made."""
        if angle == 0.0:
            return
        rotation = Rotation.from_rotvec(angle * axis).as_matrix() @ self.rotation
        if rotation[1, 1] >= math.cos(math.radians(self.max_tilt_deg)) - 1e-12:
            self.rotation = rotation


def pick(x: float, y: float, camera, width: int, height: int, centres: dict[str, NDArray[np.float64]]) -> str | None:
    """The name of the container whose centre (world (3,) m, by name) is nearest the pointer
    (x, y px from the top-left) on the screen of ``camera`` (a render ``Camera``) and within
    ``PICK_FRACTION`` of the height; None when none is (or each is behind the camera)."""
    names = [n for n, c in centres.items() if np.dot(c - camera.eye, camera.target - camera.eye) > 0]
    if not names:
        return None
    px = camera.project(np.array([centres[n] for n in names]), width, height)
    distance = np.hypot(px[:, 0] - x, px[:, 1] - y)
    k = int(np.argmin(distance))
    return names[k] if distance[k] <= PICK_FRACTION * height else None
