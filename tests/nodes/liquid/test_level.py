"""The level solver: residuals, warm-start step counts, and agreement with a hull oracle."""

import numpy as np
import pytest

from liquidlab.nodes.liquid.level import bisect_level, extrapolated_start, level_for_volume, solve_level
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt

SHAPES = ["prism", "frustum", "box", "hull"]


def world(spec, tilt_deg):
    return g.transformed(g.cavity(spec), rotation_from_tilt(*np.radians(tilt_deg)), [0, 0.2, 0])


@pytest.mark.parametrize("shape", SHAPES)
def test_cold_solves_meet_the_residual_and_the_oracle(shape, shape_specs, hull_volume_below):
    spec = shape_specs[shape]
    for tilt in [(0, 0, 0), (20, 0, 0), (0, 45, 10), (60, 30, 0), (0, 85, 0)]:
        poly = world(spec, tilt)
        cap = g.capacity(poly)
        if cap < 1e-9:  # a frustum at 85 deg: the mouth's lowest point is the lowest
            continue
        for frac in (0.003, 0.1, 0.4, 0.77, 0.999):
            target = frac * cap
            res = level_for_volume(poly, target)
            assert res.residual <= 1e-9 * target
            assert abs(hull_volume_below(poly, res.y) - target) <= 2e-9 * target
            assert res.steps <= 40


@pytest.mark.parametrize("shape", SHAPES)
def test_warm_start_takes_at_most_three_steps_through_a_tilt_sweep(shape, shape_specs):
    spec = shape_specs[shape]
    target = 0.4 * g.capacity(world(spec, (0, 0, 0)))
    last = None
    steps = []
    for deg in np.arange(0.0, 80.0, 0.5):
        poly = world(spec, (0, deg, 0))
        if g.capacity(poly) < target:
            break
        res = level_for_volume(poly, target, None if last is None else last.y)
        assert res.residual <= 1e-9 * target
        if last is not None:
            steps.append(res.steps)
        last = res
    assert len(steps) > 20 and max(steps) <= 3 and np.median(steps) <= 2


def test_a_warm_start_with_value_and_slope_is_exact_on_an_upright_prism(shape_specs):
    poly = world(shape_specs["prism"], (0, 0, 0))
    first = level_for_volume(poly, 1e-3)
    again = level_for_volume(poly, 1.2e-3, first)
    assert again.steps == 0 and again.residual <= 1e-9 * 1.2e-3


def test_empty_and_overfull_targets_clamp_to_the_bracket(shape_specs):
    poly = world(shape_specs["frustum"], (0, 30, 0))
    ys = poly.vertices[:, 1]
    assert level_for_volume(poly, 0.0).y == ys.min()
    full = g.volume_below(poly, ys.max())
    assert level_for_volume(poly, 2 * full).y == pytest.approx(ys.max())


def test_newton_beats_bisection_at_equal_residual(shape_specs):
    poly = world(shape_specs["hull"], (25, 40, 0))
    fun = lambda y: g.volume_area_below(poly, y)  # noqa: E731
    ys = poly.vertices[:, 1]
    target = 0.5 * g.capacity(poly)
    newton = solve_level(fun, target, ys.min(), ys.max())
    bisect = bisect_level(fun, target, ys.min(), ys.max())
    assert newton.residual <= 1e-9 * target and bisect.residual <= 1e-9 * target
    assert newton.y == pytest.approx(bisect.y, abs=1e-9)
    assert newton.steps < bisect.steps


def test_a_bad_slope_falls_back_to_bisection():
    # f(y) = y^3 on [0, 1] with a slope that lies (always 0): bisection must still converge.
    res = solve_level(lambda y: (y**3, 0.0), 0.125, 0.0, 1.0)
    assert res.y == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("shape", SHAPES)
def test_an_extrapolated_start_saves_newton_steps_in_a_smooth_tilt(shape, shape_specs):
    """Through a 0.1-degree tilt sweep, starting from the line through the last two levels
    takes no more steps than starting from the last level, at the same residual."""
    spec = shape_specs[shape]
    target = 0.4 * g.capacity(world(spec, (0, 0, 0)))
    levels, plain, extrapolated = [], [], []
    for deg in np.arange(0.0, 30.0, 0.1):
        poly = world(spec, (0, deg, 0))
        fun = lambda y, p=poly: g.volume_area_below(p, y)  # noqa: E731
        ys = poly.vertices[:, 1]
        if len(levels) >= 2:
            a = solve_level(fun, target, ys.min(), ys.max(), levels[-1])
            b = solve_level(fun, target, ys.min(), ys.max(), extrapolated_start(*levels[-2:]))
            assert a.residual <= 1e-9 * target and b.residual <= 1e-9 * target
            plain.append(a.steps)
            extrapolated.append(b.steps)
        levels.append(level_for_volume(poly, target, levels[-1] if levels else None).y)
    # one step throughout; the last level alone needs two where the section's area changes
    # with the level (everywhere but on a prism's side walls)
    assert max(extrapolated) <= 1 and sum(extrapolated) <= sum(plain)
    assert shape == "prism" or sum(extrapolated) < 0.8 * sum(plain)
