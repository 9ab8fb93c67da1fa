"""`play --clock-on` drives a lockstep liquid node to the same states as the recorded ones.

Reference run: a lockstep liquid node fed poses, each followed by a tick (the player's own
`/clock` in place of each recorded one), recorded inside the hub. Replay: only the recorded
poses, with `--clock-on /liquid/containers` giving one `/clock` per recorded tick, into a fresh
lockstep liquid node, recorded again. Both must hold the same container states, tick by tick.
Both runs use `--ack /liquid/containers`: the next pose goes out only once the node has answered
the last tick. Without it, a stalled process on a loaded machine lets a pose and the tick before
it reach the node in one poll round, and the node applies the pose first.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from liquidlab.messages import Clock, Pose, codec
from liquidlab.nodes.runtime import graph as g
from liquidlab.tools.recording import Recording, RecordingWriter

pytestmark = pytest.mark.timeout(120)
TICKS = 40
PERIOD_NS = 20_000_000
T0 = 1_700_000_000_000_000_000


def _source(path) -> None:
    """Poses of the held cup moving over the tank, each followed half a period later by a tick of 1/120 s."""
    w = RecordingWriter(path)
    for k in range(1, TICKS + 1):
        t = T0 + k * PERIOD_NS
        pose = Pose(target="cup", position=np.array([0.2 - 0.002 * k, 0.3, 0.0]), orientation=np.array([1.0, 0, 0, 0]))
        w.add(codec.encode("/input/pose", pose, "src:1:a", k, t), t)
        clock = Clock(stamp=k * 1_000_000_000 // 120)
        w.add(codec.encode("/clock", clock, "src:1:b", k, t + PERIOD_NS // 2), t + PERIOD_NS // 2)
    w.close()


def _states(path) -> dict[int, list]:
    with Recording(path) as rec:
        return {
            m.tick: [(c.name, c.volume, c.level, c.base.tolist(), c.orientation.tolist()) for c in m.containers]
            for m in (r.decode() for r in rec.messages(["/liquid/containers"]))
        }


def _run(lab, procs, graph, wait, out, *play_args) -> None:
    hub = lab.recording_hub(out)
    wait(lambda: g.hub_running(graph))
    liquid = procs.start("run", "liquid", "--param", "lockstep=true", "--param", "use_sim_time=true")
    wait(lambda: any(n["name"] == "liquid" for n in json.loads(procs.cli("node", "list", "--json").stdout or "[]")), 30)
    time.sleep(0.5)
    play = lab.verb("play", *play_args)
    assert play.wait(30) == 0, play.stdout.read()
    time.sleep(0.5)
    lab.stop(liquid)
    lab.stop(hub)
    wait(lambda: not g.hub_running(graph))


def test_clock_on_drives_a_lockstep_liquid_node_to_the_recorded_states(lab, procs, graph, wait, tmp_path):
    _source(tmp_path / "src.mcap")
    lockstep = ("--topics", "/input/pose", "--ack", "/liquid/containers", "--clock-on")
    _run(lab, procs, graph, wait, tmp_path / "ref.mcap", str(tmp_path / "src.mcap"), *lockstep, "/clock")
    _run(lab, procs, graph, wait, tmp_path / "replay.mcap", str(tmp_path / "ref.mcap"), *lockstep, "/liquid/containers")
    ref, replay = _states(tmp_path / "ref.mcap"), _states(tmp_path / "replay.mcap")
    assert sorted(ref) == list(range(1, TICKS + 1))
    assert replay == ref
