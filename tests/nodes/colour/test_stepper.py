"""ColourStepper without a node: the lab's container states, synthetic inflow events and
volumes, and what each tick does to the colour model (inflow, outflow, diffusion, changed)."""

from __future__ import annotations

import numpy as np
import pytest
from msgspec.structs import replace

from liquidlab.messages import InflowEvent
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.stepper import REWIND_S, VOLUME_EPS, ColourStepper
from liquidlab.nodes.world.scene import load_scene

from .test_node_scene import LAB, states

RED = [0.9, 0.1, 0.1, 1.0]


def tick_states(scene, tick: int, **volumes: float) -> dict:
    """The lab's container states (name -> ContainerState) at ``tick``, with the given
    volumes (m^3) instead of the liquid's."""
    out = {c.name: c for c in states(scene, tick).containers}
    return {n: replace(s, volume=volumes.get(n, s.volume)) for n, s in out.items()}


def event(state, volume: float = 1e-6, container: str | None = None) -> InflowEvent:
    """``volume`` (m^3) of red arriving at the middle of ``state``'s liquid surface."""
    return InflowEvent(
        container=container or state.name,
        volume=volume,
        colour=RED,
        position=[state.centre[0], state.level_y, state.centre[2]],
    )


def weight(stepper: ColourStepper, name: str) -> float:
    return {s.name: s for s in stepper.model.summary()}[name].weight


@pytest.fixture
def lab():
    return load_scene(LAB)


@pytest.fixture
def stepper(lab):
    """A stepper that has seen the lab's first state (tick 1)."""
    s = ColourStepper(ColourModel(lab))
    s.step(tick_states(lab, 1), 1)
    return s


def recorded_steps(model: ColourModel) -> list[float]:
    """The dts (s) that ``model.step`` is called with from now on."""
    dts, step = [], model.step

    def recording(dt: float) -> int:
        dts.append(dt)
        return step(dt)

    model.step = recording
    return dts


def test_the_first_state_sets_the_volumes_without_outflow_or_its_inflow(lab):
    s = ColourStepper(ColourModel(lab))  # the scene's tank holds 5 L, the state says 4 L
    first = tick_states(lab, 3, tank=4e-3)
    s.add_inflow(2, [event(first["tank"])])
    s.add_inflow(3, [event(first["tank"])])
    done = s.step(first, 3)
    assert done.moved and not done.poured and done.inflow == {} and done.changed
    assert s.pending == {} and s.tick == 3 and s.volumes["tank"] == 4e-3
    assert weight(s, "tank") == pytest.approx(4e-3 * s.model.per_m3, rel=1e-6)


def test_inflow_of_later_ticks_waits_for_their_state(stepper, lab):
    tank = tick_states(lab, 1)["tank"]
    stepper.add_inflow(2, [event(tank, 1e-6)])
    stepper.add_inflow(3, [event(tank, 2e-6)])
    before = weight(stepper, "tank")
    done = stepper.step(tick_states(lab, 2, tank=tank.volume + 1e-6), 2)
    assert done.inflow == {"tank": 1e-6} and not done.poured  # the event holds the new volume
    assert list(stepper.pending) == [3]
    assert weight(stepper, "tank") - before == pytest.approx(1e-6 * stepper.model.per_m3, rel=1e-3)


def test_an_inflow_the_model_rejects_is_returned_with_its_reason(stepper, lab):
    tank = tick_states(lab, 1)["tank"]
    stepper.add_inflow(2, [event(tank, container="jug"), event(tank, 1e-6)])
    done = stepper.step(tick_states(lab, 2, tank=tank.volume + 1e-6), 2)
    assert len(done.refused) == 1 and "jug" in done.refused[0]
    assert done.inflow == {"tank": 1e-6}


@pytest.mark.parametrize("lost, poured", [(1e-4, True), (2 * VOLUME_EPS, True), (0.5 * VOLUME_EPS, False)])
def test_outflow_above_volume_eps_leaves_the_colour(stepper, lab, lost, poured):
    volume = stepper.volumes["tank"]
    before = weight(stepper, "tank")
    done = stepper.step(tick_states(lab, 2, tank=volume - lost), 2)
    assert done.poured is poured and done.inflow == {}
    if lost > 1e-9:  # (a round-off's weight is below float32's resolution)
        assert before - weight(stepper, "tank") == pytest.approx(lost * stepper.model.per_m3, rel=1e-4)


def test_an_empty_container_keeps_no_colour_not_even_a_round_off(stepper, lab):
    """A trace below VOLUME_EPS is not an outflow, but a container the liquid says is empty
    holds none: what float32 round-off left there goes (seen in hour-long stress runs)."""
    cup = tick_states(lab, 1)["cup"]
    assert stepper.volumes["cup"] == 0.0
    stepper.add_inflow(2, [event(cup, 0.4 * VOLUME_EPS)])
    done = stepper.step(tick_states(lab, 2, cup=0.0), 2)
    assert done.inflow == {"cup": 0.4 * VOLUME_EPS} and done.poured
    assert weight(stepper, "cup") == 0.0
    field = stepper.model.fields("cup")["surface"]
    version, diffused = field.version, field.ticks_diffused
    for tick in range(3, 20):  # nothing left: no work, no new message
        assert not stepper.step(tick_states(lab, tick, cup=0.0), tick).poured
    assert (field.version, field.ticks_diffused) == (version, diffused)


def test_the_first_state_diffuses_one_tick_then_missed_ticks_one_step_and_a_repeat_none(lab):
    s = ColourStepper(ColourModel(lab))
    dts, tick = recorded_steps(s.model), 1 / lab.world.rate_hz
    same = tick_states(lab, 1)  # the same geometry at every tick
    s.step(same, 3)
    assert dts == [pytest.approx(tick)]
    assert not s.step(same, 7).moved and dts[1:] == [pytest.approx(4 * tick)]
    again = s.step(same, 7)
    assert not again.changed and again.substeps == 0 and len(dts) == 2


def test_malformed_states_raise_before_any_change(stepper, lab):
    tank = tick_states(lab, 1)["tank"]
    stepper.add_inflow(2, [event(tank)])
    with pytest.raises(ValueError, match="unknown container 'jug'"):
        stepper.step({"jug": replace(tank, name="jug")}, 2)
    assert stepper.tick == 1 and len(stepper.pending) == 1


def test_ticks_sent_again_by_a_resumed_liquid_node_change_nothing(stepper, lab):
    """A liquid node that resumed from its snapshot sends again the ticks after it: a tick's
    inflow replaces its first version until stepped; after that, its inflow and its state are
    already in the fields (counted once), and one far back (a liquid node started afresh) is
    stepped."""
    tank = tick_states(lab, 1)["tank"]
    stepper.add_inflow(2, [event(tank, 5e-6)])
    stepper.add_inflow(2, [event(tank, 1e-6)])  # the resumed node's version of tick 2
    volume = tank.volume + 1e-6
    assert stepper.step(tick_states(lab, 2, tank=volume), 2).inflow == {"tank": 1e-6}
    before = weight(stepper, "tank")
    stepper.add_inflow(2, [event(tank, 1e-6)])  # sent again, after its state: nothing is owed
    again = stepper.step(tick_states(lab, 2, tank=volume - 1e-5), 2)  # its version differs
    assert not again.changed and stepper.pending == {} and weight(stepper, "tank") == before
    assert not stepper.step(tick_states(lab, 3, tank=volume), 3).settled and weight(stepper, "tank") == before
    far = 2 + int(REWIND_S * lab.world.rate_hz) + 1
    stepper.step(tick_states(lab, far, tank=volume), far)
    assert stepper.step(tick_states(lab, 1, tank=volume - 1e-5), 1).poured  # afresh: stepped


def test_liquid_that_came_before_its_events_is_lent_the_containers_colour_until_they_come(stepper, lab):
    """The weight stays N x V when the states say more liquid came than their events (a
    respawned colour node stepping before the hub's history of what it missed has come); the
    late events then give it their colour, as much as was owed and no more."""
    volume, per_m3 = stepper.volumes["tank"], stepper.model.per_m3
    tank = {s.name: s for s in stepper.model.summary()}["tank"]
    done = stepper.step(tick_states(lab, 2, tank=volume + 3e-5), 2)
    assert done.unexplained == {"tank": pytest.approx(3e-5)} and done.changed and not done.poured
    lent = {s.name: s for s in stepper.model.summary()}["tank"]
    assert lent.weight == pytest.approx((volume + 3e-5) * per_m3, rel=1e-6)
    assert lent.average == pytest.approx(tank.average, abs=1e-6)
    state = tick_states(lab, 2)["tank"]
    stepper.add_inflow(2, [event(state, 2e-5), event(state, 2e-5)])  # late, and 1e-5 more than owed
    done = stepper.step(tick_states(lab, 3, tank=volume + 3e-5), 3)
    assert done.settled and done.unexplained == {} and stepper.owed["tank"] == pytest.approx(0, abs=1e-15)
    settled = {s.name: s for s in stepper.model.summary()}["tank"]
    assert settled.weight == pytest.approx((volume + 3e-5) * per_m3, rel=1e-6)
    expected = (tank.pigment + 3e-5 * per_m3 * np.array(RED)) / ((volume + 3e-5) * per_m3)
    np.testing.assert_allclose(settled.average, expected, atol=1e-5)


def test_a_pickled_stepper_mid_pour_steps_on_bit_for_bit_and_stores_no_solids():
    """The colour node's snapshot (DESIGN 2.4) pickles its stepper: the containers' solids and
    their world-frame copies are made again from the specs, not stored (they were most of a
    save), and the copy goes on exactly as the original through the pour and the dip."""
    import pickle

    from liquidlab.tools.bench.colour import demo_frames

    scene, frames = demo_frames(False, seconds=19.5)  # the pour at 12.5-15 s, the dip from 18 s
    cut = int(11.0 * scene.world.rate_hz)  # the cup full, on its way to the tank
    original = ColourStepper(ColourModel(scene))

    def feed(stepper, part):
        for events, message in part:
            stepper.add_inflow(message.tick, events)
            stepper.step({c.name: c for c in message.containers}, message.tick)

    feed(original, frames[:cut])
    buffers: list = []
    pickle.dumps(original.geometry, protocol=5, buffer_callback=buffers.append)
    assert buffers == [], "the geometry's solids were stored"
    copy = pickle.loads(pickle.dumps(original))
    feed(original, frames[cut:])
    feed(copy, frames[cut:])

    def fields(stepper):
        return [
            (n, g.surface and g.surface.field.u, g.side and g.side.field.u)
            for n, g in stepper.model._containers.items()
        ]

    for (name, *mine), (_, *theirs) in zip(fields(original), fields(copy), strict=True):
        for a, b in zip(mine, theirs, strict=True):
            assert (a is None) == (b is None), name
            assert a is None or np.array_equal(a, b), name
