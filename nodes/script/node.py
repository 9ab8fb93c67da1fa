"""The `script` node: plays a keyframed path (keyframes.py) on `/input/pose`."""

from __future__ import annotations

from pathlib import Path

from liquidlab.messages import Pose, topics
from liquidlab.nodes.runtime.lockstep import Follower
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param

from .keyframes import load_script

DEMO = Path(__file__).parent / "scripts" / "demo.toml"


class ScriptNode(Node):
    """Publishes the pose of the script `path` (the lab demo if empty) at `rate` Hz.

    Script time starts at the first tick at which something subscribes to `/input/pose` (so
    a liquid node that starts later sees the whole demo; `wait=false`: at the first tick), and
    with `use_sim_time` not before the first `/clock`; in lockstep it is simulated time, one
    pose per tick. Each pose is stamped with the graph time it was computed for.
    """

    kind = "script"
    parameters = (
        Param("path", str, "", "keyframe file (TOML); empty: the lab demo"),
        Param("loop", bool, False, "start again after the last keyframe (else hold it)"),
        Param("rate", float, 60.0, "poses per second", minimum=1e-3),
        Param("target", str, "", "container to move (empty: the script's own target)"),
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
        self.script = load_script(self.params.path or DEMO)
        self.target = self.params.target or self.script.target
        self.start_ns: int | None = None
        self.pose = self.publisher(topics.POSE)
        if self.params.lockstep:  # script time is simulated time: one pose per tick, from 0
            self.start_ns = 0
            follower = Follower(self, on_tick=self.publish_at, republish=lambda: self.publish_at(follower.worked or 0))
        else:
            self.timer(1.0 / self.params.rate, self.tick)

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
        """The pose for graph time ``now`` (ns), stamped with it."""
        assert self.start_ns is not None  # set before the first pose
        position, orientation = self.script.at((now - self.start_ns) * 1e-9, self.params.loop)
        msg = Pose(target=self.target, position=position, orientation=orientation)
        msg.header.stamp = now
        self.pose.publish(msg)
