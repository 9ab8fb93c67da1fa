"""Particles: faucet counts, exact Verlet, capture through the mouth, walls never crossed."""

from dataclasses import replace

import numpy as np
import pytest

from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.liquid.particles import Faucet, ParticleSet, advance
from liquidlab.nodes.world.scene import FaucetSpec

from .conftest import CUP, scene_with


def test_faucet_keeps_the_fractional_remainder():
    spec = FaucetSpec("tap", rate_ml_per_s=4.44)
    f = Faucet(spec, particles_per_ml=10.0, dt=1 / 120)  # 0.37 particles per tick
    counts = [f.count() for _ in range(1000)]
    assert set(counts) == {0, 1}
    assert sum(counts) == int(np.floor(4.44 * 10 * 1000 / 120 + 1e-9))


def test_verlet_is_exact_for_constant_gravity():
    ps = ParticleSet.empty()
    x0, v0, dt, grav = np.array([0.1, 2.0, -0.3]), np.array([0.4, 0.1, -0.2]), 1 / 120, 9.81
    ps.add(x0[None], v0, (1, 0, 0, 1), 1e-7, 0, dt, grav)
    for n in range(1, 37):
        advance(ps, [], [], -100.0, dt, grav)
        t = n * dt
        exact = x0 + v0 * t + 0.5 * np.array([0, -grav, 0]) * t * t
        assert np.abs(ps.pos[0] - exact).max() < 1e-12


def test_particles_below_the_floor_are_removed_and_counted():
    m = LiquidModel(scene_with(floor_y=0.0))
    m.add_particles([[0, 0.05, 0], [0.1, 0.3, 0]], [0, 0, 0], volume=2e-7)
    steps = 0
    while len(m.particles()[0]) == 2:
        m.step()
        steps += 1
    # the first one falls 5 cm in sqrt(2 h / g) = 0.101 s: tick 13 at 120 Hz
    assert steps == int(np.ceil(np.sqrt(2 * 0.05 / 9.81) * 120))
    led = m.ledger()
    assert led.removed == pytest.approx(2e-7) and abs(led.imbalance) < 1e-18


def test_drops_into_the_mouth_are_captured_at_the_level():
    m = LiquidModel(scene_with([CUP], floor_y=-1.0))
    rng = np.random.default_rng(1)
    # within the bottom's inscribed circle, so every drop falls clear of the sloping walls
    pts = np.column_stack([rng.uniform(-0.02, 0.02, 300), np.full(300, 0.4), rng.uniform(-0.02, 0.02, 300)])
    m.add_particles(pts, [0, 0, 0], colour=(1, 0, 0, 1))
    events = []
    for _ in range(60):
        level = m.containers()[0].level_y
        new = m.step()
        # each drop lands on the level it met (last tick's), straight below where it fell from
        assert all(e.position[1] == pytest.approx(level, abs=1e-12) for e in new)
        events += new
    assert len(events) == 300 and len(m.particles()[0]) == 0
    cup = m.containers()[0]
    assert cup.volume == pytest.approx(100e-6 + 300 * 1e-7)
    landed = {tuple(np.round(e.position[::2], 9)) for e in events}
    assert landed == {tuple(np.round(p[::2], 9)) for p in pts}
    assert {e.source for e in events} == {"faucet"}
    assert all(e.container == "cup" and e.colour.tolist() == [1, 0, 0, 1] for e in events)


@pytest.mark.parametrize("spread", [0.0, 0.5, 3.0])
def test_air_spread_is_a_random_walk_of_its_stated_size(spread):
    """R_i (DESIGN 3.4): each tick a N(0, (a dt^2)^2) push per axis; after n ticks from rest a
    particle is off by sum_j (n - j + 1) R_j, of variance (a dt^2)^2 n (n + 1) (2n + 1) / 6."""
    model = LiquidModel(scene_with(air_spread=spread))
    k, n = 4000, 60
    model.add_particles(np.tile([0.0, 100.0, 0.0], (k, 1)), [0, 0, 0])
    for _ in range(n):
        model.step()
    pos = model._particles.pos
    sigma = spread * model.dt**2 * np.sqrt(n * (n + 1) * (2 * n + 1) / 6)
    if spread == 0:
        assert (pos[:, [0, 2]] == 0).all()
        return
    assert pos[:, 0].std() == pytest.approx(sigma, rel=0.05)
    assert pos[:, 2].std() == pytest.approx(sigma, rel=0.05)
    assert abs(pos[:, 0].mean()) < 4 * sigma / np.sqrt(k)
    again = LiquidModel(scene_with(air_spread=spread))  # seeded: the same pushes again
    again.add_particles(np.tile([0.0, 100.0, 0.0], (k, 1)), [0, 0, 0])
    for _ in range(n):
        again.step()
    assert (again._particles.pos == pos).all()


def test_a_teleported_full_cup_pours_at_rest_not_flung(quat):
    """A pose jump (a tracker's dropout ending) is no motion: what the cup pours at the jump
    leaves at the pour's own small speed, not at the lip's apparent 10 m/s."""
    model = LiquidModel(scene_with([replace(CUP, volume_ml=200.0)]))
    model.step()
    model.set_pose("cup", [0.0, 0.4, 0.0], quat(theta=110))  # 30 cm up and turned over at once
    model.step()
    ps = model._particles
    assert len(ps.pos) > 1000  # nearly all of it poured
    assert np.linalg.norm((ps.pos - ps.prev) / model.dt, axis=1).max() < 1.5
