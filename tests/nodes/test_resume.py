"""A stateful node killed with SIGKILL and started again goes on from its snapshot (DESIGN 2.4).

Real processes and the real hub: the node saves into a state folder as under the launcher,
the test kills it with SIGKILL and starts it again with the same environment.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from liquidlab.messages import Pose, topics
from liquidlab.nodes.runtime import client
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.snapshot import LAUNCH_ID_ENV, STATE_DIR_ENV

pytestmark = pytest.mark.timeout(120)

RATE_HZ = 120.0  # launch/scenes/lab.toml
UNDER_FAUCET = Pose(target="cup", position=np.array([0.16, 0.25, 0.0]), orientation=np.array([1.0, 0, 0, 0]))


@pytest.fixture
def state_env(tmp_path):
    folder = tmp_path / "state"
    folder.mkdir(mode=0o700)
    return {STATE_DIR_ENV: str(folder), LAUNCH_ID_ENV: "resume-test"}


def states_by_tick(probe: Node) -> dict:
    """tick -> (volumes, levels, ledger) as the probe hears them, from every publisher."""
    got: dict = {}
    probe.subscribe(
        topics.CONTAINERS,
        lambda m: got.setdefault(m.tick, {}).update(
            volumes=[c.volume for c in m.containers], levels=[c.level_y for c in m.containers]
        ),
        policy="all",
    )
    probe.subscribe(topics.LEDGER, lambda m: got.setdefault(m.tick, {}).update(ledger=m), policy="all")
    return got


def pour_for(probe: Node, seconds: float) -> None:
    pose = probe.publisher(topics.POSE)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pose.publish(UNDER_FAUCET)
        probe.spin(0.02)


def test_a_killed_liquid_node_goes_on_from_its_state_of_at_most_0_1_s_before(procs, state_env):
    probe = Node(name="probe")
    got = states_by_tick(probe)
    liquid = procs.start("run", "liquid", env=state_env)
    try:
        pour_for(probe, 4.0)  # the cup fills under the faucet: every tick changes the state
        liquid.kill()
        liquid.wait(5)
        probe.spin(0.3)
        before = dict(got)
        last = max(before)
        assert before[last]["volumes"][1] > 1e-5, "the cup caught nothing before the kill"
        got.clear()
        procs.start("run", "liquid", env=state_env)
        pour_for(probe, 2.0)  # the same input as before the kill
        after = dict(got)
        first = min(after)
        assert last - first < 0.1 * RATE_HZ, f"rewound {last - first + 1} ticks, more than 0.1 s"
        assert first <= last + 1, f"ticks {last + 1} to {first - 1} are lost"
        overlap = [t for t in after if t in before]  # none when the kill came just after a snapshot
        for tick in overlap:  # the same state, the same input: the same ticks as before the kill
            np.testing.assert_allclose(after[tick]["volumes"], before[tick]["volumes"], rtol=0, atol=1e-12)
            np.testing.assert_allclose(after[tick]["levels"], before[tick]["levels"], rtol=0, atol=1e-12)
        ledgers = [s["ledger"] for s in (*before.values(), *after.values()) if "ledger" in s]
        assert {led.initial for led in ledgers} == {ledgers[0].initial}
        assert max(abs(led.imbalance) for led in ledgers) <= 1e-9
        assert max(after) > last + 0.5 * RATE_HZ  # and it went on ticking
    finally:
        probe.close()


def test_a_foreign_snapshot_is_refused_and_the_node_starts_from_its_scene(procs, state_env, tmp_path):
    folder = tmp_path / "state"
    probe = Node(name="probe")
    got = states_by_tick(probe)
    liquid = procs.start("run", "liquid", env=state_env)
    try:
        pour_for(probe, 2.0)
        liquid.kill()
        liquid.wait(5)
        got.clear()
        # the same file, read by a node of another launch
        again = procs.start("run", "liquid", env={**state_env, LAUNCH_ID_ENV: "another-launch"})
        probe.spin(3.0)
        assert min(got) < 0.5 * RATE_HZ, f"started at tick {min(got)}, not from the scene"
        assert got[min(got)]["volumes"][1] == 0.0  # the scene's empty cup
        again.kill()
        out = again.communicate(timeout=5)[0]
        assert "refused_snapshots" in out and "foreign: launch is 'resume-test'" in out, out
        assert (folder / "liquid.1.snapshot").exists()
    finally:
        probe.close()


PER_M3 = 10.0 * 1e6  # particles_per_ml of lab.toml, per cubic metre
ASIDE = Pose(target="cup", position=np.array([-0.3, 0.25, 0.0]), orientation=np.array([1.0, 0, 0, 0]))


def colour_probe() -> tuple[Node, list, dict]:
    """A probe node, the colour summaries it hears and the liquid's volumes by tick."""
    probe = Node(name="probe")
    summaries: list = []
    volumes: dict = {}
    probe.subscribe(topics.SUMMARY, summaries.append, policy="all")
    probe.subscribe(
        topics.CONTAINERS, lambda m: volumes.update({m.tick: {c.name: c.volume for c in m.containers}}), policy="all"
    )
    return probe, summaries, volumes


def test_a_killed_colour_node_goes_on_from_its_pigment_fields(procs, state_env):
    probe, summaries, volumes = colour_probe()
    procs.start("run", "liquid", env=state_env)
    colour = procs.start("run", "colour", env=state_env)
    pose = probe.publisher(topics.POSE)
    try:
        pour_for(probe, 5.0)  # the faucet's red fills the cup
        for _ in range(20):  # then the cup is put aside, out of the stream
            pose.publish(ASIDE)
            probe.spin(0.05)
        # Until the cup holds still: a loaded liquid node moves it late, and drops still falling
        # from the stream land in it after the pose is sent.
        end, weight = time.monotonic() + 15, None
        while time.monotonic() < end:
            probe.spin(0.5)
            held = {c.name: c for c in summaries[-1].containers}["cup"].weight
            if held == weight:
                break
            weight = held
        red = {c.name: c for c in summaries[-1].containers}["cup"]
        assert red.average[0] > 0.8 and red.average[1] < 0.2, red.average
        colour.kill()
        colour.wait(5)
        summaries.clear()
        procs.start("run", "colour", env=state_env)
        end = time.monotonic() + 20
        while time.monotonic() < end and len(summaries) < 20:
            probe.spin_once(0.05)
        assert summaries, "the colour node did not come back"
        for summary in summaries:  # from its first message on: the cup it had, not the scene's
            cup = {c.name: c for c in summary.containers}["cup"]
            np.testing.assert_allclose(cup.average, red.average, atol=1e-3)
            if summary.tick in volumes:
                assert cup.weight == pytest.approx(volumes[summary.tick]["cup"] * PER_M3, rel=1e-6)
    finally:
        probe.close()


def test_a_colour_node_killed_while_liquid_pours_in_gets_every_event_it_missed(procs, state_env):
    """What the liquid node sent while the colour node was down comes from the hub's history of
    /liquid/inflow: once back, the cup's weight is N x V of the liquid's cup at every tick,
    and no volume is left whose colour the colour node had to guess (it may step before the
    history comes, lending what came the cup's colour until it does)."""
    probe, summaries, volumes = colour_probe()
    procs.start("run", "liquid", env=state_env)
    colour = procs.start("run", "colour", env=state_env)
    try:
        pour_for(probe, 3.0)
        colour.kill()
        colour.wait(5)
        down_at = max(volumes)
        pour_for(probe, 1.5)  # the cup goes on filling while nobody colours it
        summaries.clear()
        procs.start("run", "colour", env=state_env)
        pour_for(probe, 4.0)
        back = [s for s in summaries if s.tick in volumes]
        assert back and back[0].tick > down_at + 0.5 * RATE_HZ, "the colour node did not come back"
        for summary in back:
            cup = {c.name: c for c in summary.containers}["cup"]
            assert cup.weight == pytest.approx(volumes[summary.tick]["cup"] * PER_M3, rel=1e-6), summary.tick
        # a tick's state may come a moment before its inflow event (two topics): owed until it does
        owed = [None]
        end = time.monotonic() + 3.0
        while owed[-1] != {} and time.monotonic() < end:
            owed.append(next(n["owed_ml"] for n in client.query("nodes") if n["name"] == "colour"))
            probe.spin(0.1)
        assert owed[-1] == {}, owed[-3:]
    finally:
        probe.close()
