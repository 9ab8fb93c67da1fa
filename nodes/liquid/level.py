"""The level from the volume: solve f(y) = V for an increasing f with slope f'(y) = area.

Safeguarded Newton (DESIGN 3.3): a bracket [lo, hi] shrinks with every evaluation and a Newton
step that leaves it is replaced by bisection, so it always converges; warm-started from the
last tick it takes 1-3 steps. Plain bisection is kept for the benchmark comparison.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from liquidlab.nodes.world.geometry import Polyhedron, volume_area_below

# f(y) -> (value, slope): volume (m^3) below the plane Y = y and the free surface area (m^2).
LevelFunction = Callable[[float], tuple[float, float]]

RTOL = 1e-9  # relative volume residual (DESIGN 3.3)
ATOL = 1e-15  # m^3 (1e-9 mL): the floor of the tolerance for nearly empty containers
MAX_STEPS = 200


@dataclass(frozen=True)
class LevelResult:
    """A solved level: ``y`` (m, world), Newton/bisection ``steps``, |f(y) - V| (m^3), and
    f(y) and f'(y) there (for the next warm start; NaN when not evaluated)."""

    y: float
    steps: int
    residual: float
    value: float = float("nan")
    slope: float = float("nan")

    def predict(self, target: float) -> float:
        """A warm start for a new target: one Newton step from this solution."""
        if self.slope > 0:
            return self.y + (target - self.value) / self.slope
        return self.y


def extrapolated_start(y_before: float, y_last: float) -> float:
    """A warm start (m) for the level at the next pose of a smooth move: the line through the
    levels at the last two poses. Its error is second order in the step (the last level's is
    first order), so Newton usually needs one step fewer."""
    return 2.0 * y_last - y_before


def solve_level(
    fun: LevelFunction,
    target: float,
    lo: float,
    hi: float,
    y0: float | None = None,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> LevelResult:
    """Safeguarded Newton for fun(y) = target on [lo, hi].

    Parameters
    ----------
    fun : callable
        y -> (f(y), f'(y)), f increasing on [lo, hi].
    target : float
        The volume V (m^3). At or below f(lo) the answer is lo; at or above f(hi) it is hi.
    lo, hi : float
        The bracket (m): the lowest and highest vertex heights.
    y0 : float, optional
        Warm start (the last tick's level); the bracket's middle when None.
    rtol, atol : float
        Stop when |f(y) - target| <= rtol * target + atol.
    """
    tol = rtol * abs(target) + atol
    y = 0.5 * (lo + hi) if y0 is None else min(max(y0, lo), hi)
    steps = 0
    while True:
        f, slope = fun(y)
        r = f - target
        if abs(r) <= tol or steps >= MAX_STEPS or hi - lo <= 1e-15 * max(abs(hi), 1.0):
            return LevelResult(y, steps, abs(r), f, slope)
        if r < 0:
            lo = y
        else:
            hi = y
        y_new = y - r / slope if slope > 0 else lo - 1.0
        if not lo < y_new < hi:
            y_new = 0.5 * (lo + hi)
        y = y_new
        steps += 1


def bisect_level(
    fun: LevelFunction, target: float, lo: float, hi: float, rtol: float = RTOL, atol: float = ATOL
) -> LevelResult:
    """Plain bisection for fun(y) = target (the benchmark's baseline; slope unused)."""
    tol = rtol * abs(target) + atol
    steps = 0
    while True:
        y = 0.5 * (lo + hi)
        r = fun(y)[0] - target
        if abs(r) <= tol or steps >= MAX_STEPS or hi - lo <= 1e-15 * max(abs(hi), 1.0):
            return LevelResult(y, steps, abs(r))
        lo, hi = (y, hi) if r < 0 else (lo, y)
        steps += 1


def level_for_volume(poly: Polyhedron, volume: float, warm: float | LevelResult | None = None) -> LevelResult:
    """The world height of the liquid surface when ``poly`` (world frame) holds ``volume``.

    ``warm`` is a start height, or the last result (its value and slope give a predicted start,
    exact while the surface only cuts the side walls of a prism).
    """
    ys = poly.vertices[:, 1]
    lo, hi = float(ys.min()), float(ys.max())
    if volume <= 0:
        return LevelResult(lo, 0, 0.0, 0.0, 0.0)
    y0 = warm.predict(volume) if isinstance(warm, LevelResult) else warm
    return solve_level(lambda y: volume_area_below(poly, y), volume, lo, hi, y0)
