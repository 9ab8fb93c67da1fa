"""Ripples: zero mean, bounded, CFL-limited substeps, and no work while still."""

import numpy as np
import pytest

from liquidlab.nodes.liquid import ripples as rp
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.scene import ContainerSpec

SPEC = ContainerSpec("tank", shape="prism", sides=8, radius=0.12, height=0.2)


def tank_ripples():
    c, r = g.enclosing_sphere(SPEC)
    ripples = rp.Ripples(0.003, r, 1 / 120)
    poly = g.cavity(SPEC)
    ripples.set_surface(c, 0.1, 0, lambda: g.section(poly, 0.1))
    return ripples


def excite(ripples, rng, k=20):
    pts = np.column_stack([rng.uniform(-0.08, 0.08, k), np.full(k, 0.1), rng.uniform(-0.08, 0.08, k)])
    ripples.excite_drops(pts, np.full(k, 1e-7))


def run(ripples, steps, rng, every=50):
    worst_mean, peak = 0.0, 0.0
    for n in range(steps):
        if n % every == 0:
            excite(ripples, rng)
        ripples.step(depth=0.1, gravity=9.81)
        u = ripples.u[ripples.mask]
        assert np.isfinite(u).all()
        worst_mean = max(worst_mean, abs(u.mean()))
        peak = max(peak, np.abs(u).max())
    return worst_mean, peak


def test_the_mask_is_the_cross_section():
    ripples = tank_ripples()
    area = ripples.mask.sum() * 0.003**2
    assert area == pytest.approx(g.area_at(g.cavity(SPEC), 0.1), rel=0.03)
    assert not ripples.mask[0, 0] and ripples.mask[ripples.n // 2, ripples.n // 2]


def test_mean_stays_zero_and_the_field_stays_bounded():
    rng = np.random.default_rng(2)
    worst_mean, peak = run(tank_ripples(), 10_000, rng)
    assert worst_mean <= 1e-12
    assert peak < 0.01  # 10 mm: bounded far below the 0.1 m depth


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_mean_and_bounds_over_1e5_steps():
    rng = np.random.default_rng(3)
    worst_mean, peak = run(tank_ripples(), 100_000, rng)
    assert worst_mean <= 1e-12 and peak < 0.01


def test_substeps_keep_the_courant_number_below_the_v_form_limit():
    ripples = tank_ripples()
    excite(ripples, np.random.default_rng(1))
    subs = ripples.step(depth=0.1, gravity=9.81)
    c = min(np.sqrt(9.81 * 0.1), rp.MAX_SPEED)
    assert c * (1 / 120) / subs / 0.003 <= rp.COURANT <= 1 / np.sqrt(2)
    assert subs == int(np.ceil(c / 120 / 0.003 / rp.COURANT))


def test_a_still_surface_costs_nothing_and_waves_die_out():
    ripples = tank_ripples()
    assert ripples.step(0.1, 9.81) == 0 and ripples.field() is None
    excite(ripples, np.random.default_rng(4))
    f = ripples.field()
    assert f is not None and f.heights.shape == f.mask.shape == (ripples.n, ripples.n)
    for _ in range(5000):
        if ripples.step(0.1, 9.81) == 0:
            break
    assert ripples.still and ripples.field() is None


def test_acceleration_tilts_the_surface_against_it_and_a_teleport_is_capped_by_the_depth():
    ripples = tank_ripples()
    ripples.set_acceleration(np.array([5.0, 0.0, 0.0]), 9.81, 0.1)
    ripples.step(0.1, 9.81)
    u, m = ripples.u, ripples.mask
    mid = ripples.n // 2
    row = u[mid][m[mid]]
    assert row[0] > 0 > row[-1]  # the liquid piles up at the back (-x side)
    capped, at_limit = tank_ripples(), tank_ripples()
    capped.set_acceleration(np.array([1e6, 0.0, 0.0]), 9.81, 0.1)
    at_limit.set_acceleration(np.array([2 * 9.81, 0.0, 0.0]), 9.81, 0.1)
    assert np.abs(capped.tilt).max() == pytest.approx(0.05, rel=1e-12)  # half the depth
    assert np.allclose(capped.tilt, at_limit.tilt, rtol=1e-9, atol=1e-15)


def test_a_steady_acceleration_settles_on_the_equilibrium_slope():
    """Held at a = 2 m/s^2 along x, the surface sloshes and settles on -a x / g (zero mean)."""
    ripples = tank_ripples()
    a, g_ = 2.0, 9.81
    ripples.set_acceleration(np.array([a, 0.0, 0.0]), g_, 0.1)
    for _ in range(3000):
        ripples.step(0.1, g_)
    x = (np.arange(ripples.n) - 0.5 * (ripples.n - 1)) * ripples.d
    want = -a * np.broadcast_to(x[None, :], ripples.u.shape)[ripples.mask] / g_
    got = ripples.u[ripples.mask]
    assert np.abs(got - (want - want.mean())).max() < 1e-4 * np.abs(want).max()
    ripples.set_acceleration(np.zeros(3), g_, 0.1)  # stopped: it sloshes back to flat
    for _ in range(3000):
        if not ripples.step(0.1, g_):
            break
    assert ripples.field() is None


def test_stepping_only_the_mask_box_matches_stepping_the_whole_grid():
    """Outside the mask's bounding box u = v = 0 and no face carries flux: stepping the box
    alone must give the same field as stepping every cell (the oracle)."""
    boxed, full = tank_ripples(), tank_ripples()
    n = full.n
    full._use_box((slice(0, n), slice(0, n)))
    assert boxed._lap.size < 0.8 * full._lap.size
    for r in (boxed, full):
        run(r, 300, np.random.default_rng(5))
    assert np.array_equal(boxed.u, full.u) and np.array_equal(boxed.v, full.v)
    assert np.abs(boxed.u).max() > 1e-6


def _carry(model, ticks, quat):
    """Move the cup as the demo does (1 s from x = 0.05 to 0.16, smoothstep); per tick its
    state and ripple field."""
    out = []
    for k in range(ticks):
        s = min(k / 120, 1.0)
        x = 0.05 + 0.11 * s * s * (3 - 2 * s)
        model.set_pose("cup", [x, 0.30, 0.0], quat())
        model.step()
        out.append(({c.name: c for c in model.containers()}["cup"], model.ripples("cup")))
    return out


def test_an_empty_container_has_no_ripples_however_it_moves(lab_with, quat):
    """No liquid, no surface: carried and shaken, it has nothing to show (an empty cup once
    gathered a 0.2 m "wave" with no restoring force, drawn as spikes when liquid came)."""
    for state, field in _carry(lab_with(0.0), 200, quat):
        assert state.volume == 0.0 and field is None


@pytest.mark.parametrize("cup_ml", [1.0, 50.0])
def test_ripples_of_a_carried_cup_stay_within_its_depth(lab_with, quat, cup_ml):
    for state, field in _carry(lab_with(cup_ml), 240, quat):
        if field is not None:
            depth = state.level_y - state.base[1]  # upright: the base is its bottom
            assert np.abs(field.heights).max() < depth, state


@pytest.mark.parametrize("shape, mode", [("square", 1), ("round", 2)])
def test_a_standing_wave_rings_at_the_wave_equations_frequency_and_keeps_the_stated_amplitude(shape, mode):
    """The first standing waves of a square and a round tank against c pi m / L and c j'_m / R
    (within 1.5 % at 3 mm), and the amplitude kept per tick against DECAY_PER_TICK."""
    from liquidlab.tools.bench.liquid_accuracy import standing_wave

    ringing = standing_wave(shape, mode, 0.003, rp.COURANT, 1.0, 6.0)
    assert ringing["omega"] == pytest.approx(ringing["exact"], rel=0.015)
    assert ringing["kept_per_tick"] == pytest.approx(1.0, abs=1e-6)
    damped = standing_wave(shape, mode, 0.003, rp.COURANT / 2, rp.DECAY_PER_TICK, 2.0)  # two substeps
    assert damped["kept_per_tick"] == pytest.approx(rp.DECAY_PER_TICK, abs=2e-5)
