"""The `script` node: plays keyframed paths (keyframes.py) on `/input/pose`, one per target."""

from __future__ import annotations

import math
from pathlib import Path

from liquidlab.messages import Pose, topics
from liquidlab.nodes.runtime.lockstep import Follower
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.world.scene import demo_path, load_scene

from .keyframes import load_scripts

DEMO = Path(__file__).parent / "scripts" / "demo.toml"


class ScriptNode(Node):
    """Publishes the poses of the script `path` (the lab demo if empty) at `rate` Hz: one per
    target the script moves, each tick.

    Script time starts at the first tick at which something subscribes to `/input/pose` (so
    a liquid node that starts later sees the whole demo; `wait=false`: at the first tick), and
    with `use_sim_time` not before the first `/clock`; in lockstep it is simulated time, one
    pose per tick. Each pose is stamped with the graph time it was computed for.
    """

    kind = "script"
    parameters = (
        Param("path", str, "", "keyframe file (TOML); empty: the scene's demo, else the lab's"),
        Param("scene", str, "", "scene file whose `demo` plays when path is empty"),
        Param("loop", bool, False, "start again after the last keyframe (else hold it)"),
        Param("rate", float, 60.0, "poses per second", minimum=1e-3),
        Param("target", str, "", "container to move (empty: the script's own target; a script of one target only)"),
        Param("wait", bool, True, "start when something subscribes to /input/pose (else at once)"),
        Param(
            "lockstep",
            bool,
            False,
            "one pose per /clock, for its simulated time, answered on /clock/done (runtime.lockstep)",
        ),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        self.scripts = load_scripts(self.params.path or self._demo())
        if self.params.target and len(self.scripts) > 1:
            names = ", ".join(s.target for s in self.scripts)
            raise ValueError(f"target: the script moves several containers ({names}); leave target empty")
        self.targets = [self.params.target or s.target for s in self.scripts]
        self.start_ns: int | None = None
        self.pose = self.publisher(topics.POSE)
        if self.params.lockstep:  # script time is simulated time: one pose per tick, from 0
            self.start_ns = 0
            follower = Follower(self, on_tick=self.publish_at, republish=lambda: self.publish_at(follower.worked or 0))
        else:
            self.timer(1.0 / self.params.rate, self.tick)

    def _demo(self) -> Path:
        """The scene's demo script, or the lab's demo when it names none."""
        scene = load_scene(self.params.scene) if self.params.scene else None
        return demo_path(scene) if scene is not None and scene.demo else DEMO

    def tick(self) -> None:
        now = self.now()
        if now == 0:
            return  # following /clock and none has come yet
        if self.start_ns is None:
            if self.params.wait and not self.pose.has_subscribers():
                return
            self.start_ns = now
        self.publish_at(now)

    def publish_at(self, now: int) -> None:
        """Each target's pose for graph time ``now`` (ns), stamped with it."""
        assert self.start_ns is not None  # set before the first pose
        t = (now - self.start_ns) * 1e-9
        period = max(s.duration for s in self.scripts)  # every path loops together
        if self.params.loop and period > 0:
            t = math.fmod(t, period)
        for script, target in zip(self.scripts, self.targets):
            position, orientation = script.at(t)
            msg = Pose(target=target, position=position, orientation=orientation)
            msg.header.stamp = now
            self.pose.publish(msg)
