"""The bench scene (launch/scenes/bench.toml) played by its demo through the liquid model, as
the lab plays it (poses at 60 Hz, ticks at 120 Hz): two held containers and two fixed guests
of the bath, one held container pouring into a fixed one and another dipped into a guest."""

import numpy as np
import pytest

from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.script.keyframes import load_scripts
from liquidlab.nodes.world.scene import demo_path, load_scene


@pytest.fixture(scope="module")
def played(scene_file):
    scene = load_scene(scene_file("bench"))
    model, scripts = LiquidModel(scene), load_scripts(demo_path(scene))
    total = sum(c.volume_ml for c in scene.containers) * 1e-6
    seen = []
    for i in range(int(max(s.duration for s in scripts) * scene.world.rate_hz)):
        if i % 2 == 0:
            for s in scripts:
                model.set_pose(s.target, *s.at(i / scene.world.rate_hz))
        model.step()
        states = {c.name: c for c in model.containers()}
        ledger = model.ledger()
        seen.append((states, ledger))
        assert abs(ledger.imbalance) <= 1e-9 * total, f"tick {i}"
    return seen


def test_both_cups_stand_in_the_bath_from_the_first_tick(played):
    states, _ = played[0]
    assert states["red"].dipped_in == states["yellow"].dipped_in == "bath"
    assert states["beaker"].dipped_in is None and states["tube"].dipped_in is None


def test_the_beaker_fills_and_runs_the_red_cup_over_into_the_bath(played):
    beaker = np.array([s["beaker"].volume for s, _ in played])
    assert beaker.max() > 300e-6  # filled under the tap
    red = played[-1][0]["red"]
    assert red.volume == pytest.approx(red.max_volume, rel=1e-9)  # brim full
    assert red.level_y == pytest.approx(red.outflow_point[1], abs=1e-9)
    ledger = played[-1][1]
    assert ledger.removed <= 1e-6  # a drop may splash past; the pour and the overflow do not


def test_the_tube_scoops_from_the_yellow_cup_which_stands_in_the_bath(played):
    dipped = [s for s, _ in played if s["tube"].dipped_in]
    assert dipped and all(s["tube"].dipped_in == "yellow" and s["yellow"].dipped_in == "bath" for s in dipped)
    start, end = played[0][0], played[-1][0]
    scooped = end["tube"].volume
    assert scooped > 30e-6 and end["tube"].dipped_in is None
    assert start["yellow"].volume - end["yellow"].volume == pytest.approx(scooped, rel=1e-12)


def test_a_pickled_bench_model_steps_on_bit_for_bit(scene_file):
    """The liquid node's snapshot (DESIGN 2.4) of a scene with fixed guests: their kept volume
    profiles travel with it."""
    import pickle

    scene = load_scene(scene_file("bench"))
    model = LiquidModel(scene)
    for _ in range(200):
        model.step()
    copy = pickle.loads(pickle.dumps(model))
    for _ in range(100):
        model.step()
        copy.step()

    def state(m):
        return [(c.name, c.volume, c.level_y, c.base.tolist(), c.dipped_in, c.displaced_volume) for c in m.containers()]

    assert state(model) == state(copy)
    assert model._particles.pos.tolist() == copy._particles.pos.tolist()
