"""The `mouse` node: `/render/pointer` (and `/render/view`) to `/input/pose` (mapping.py)."""

from __future__ import annotations

from liquidlab.messages import Pose, topics
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.world.scene import load_scene

from .mapping import PointerMapping, parse_box

REFRESH_S = 1.0  # the pose is re-sent this often, for subscribers that joined late


class MouseNode(Node):
    """Moves the scene's held container (or `target`) with the window's pointer."""

    kind = "mouse"
    parameters = (
        Param("scene", str, "launch/scenes/lab.toml", "scene file: the held container and its start"),
        Param("target", str, "", "container to move (empty: the scene's first held one)"),
        Param("box", str, "-0.3,0.01,-0.3,0.3,0.6,0.3", "x0,y0,z0,x1,y1,z1: where its base may go (m)"),
        Param("metres_per_px", float, 0.001, "drag scale until a /render/view arrives", minimum=1e-6),
        Param("wheel_step", float, 0.01, "rise per wheel step (m)", minimum=0.0),
        Param("tilt_deg_per_px", float, 0.5, "tilt per pixel of Shift-drag (deg)", minimum=0.0),
        Param("max_tilt_deg", float, 150.0, "largest tilt from upright (deg)", minimum=0.0),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        scene = load_scene(self.params.scene)
        held = [c for c in scene.containers if c.role == "held"]
        chosen = [c for c in held if c.name == self.params.target] if self.params.target else held[:1]
        if not chosen:
            names = ", ".join(c.name for c in held) or "none"
            raise ValueError(f"{scene.path}: no held container {self.params.target!r} (held: {names})")
        self.target = chosen[0].name
        lo, hi = parse_box(self.params.box)
        p = self.params
        self.mapping = PointerMapping(
            chosen[0].base,
            chosen[0].tilt_deg,
            lo,
            hi,
            p.metres_per_px,
            p.wheel_step,
            p.tilt_deg_per_px,
            max_tilt_deg=p.max_tilt_deg,
        )
        self.pose = self.publisher(topics.POSE)
        # Every pointer message: wheel steps are per message, and drags are deltas between them.
        self.subscribe(topics.POINTER, self.on_pointer, policy="all")
        self.subscribe(topics.VIEW, self.on_view)
        self.timer(REFRESH_S, self.send)

    def on_pointer(self, msg) -> None:
        try:
            changed = self.mapping.update(msg.x, msg.y, msg.buttons, msg.wheel, msg.keys)
        except ValueError as exc:
            self.count("rejected_pointer", f"{topics.POINTER.name}: {exc}")
            return
        if changed:
            self.send()

    def on_view(self, msg) -> None:
        self.mapping.set_view(msg.eye, msg.target, msg.fov_deg, msg.height)

    def send(self) -> None:
        position, orientation = self.mapping.pose()
        self.pose.publish(Pose(target=self.target, position=position, orientation=orientation))
