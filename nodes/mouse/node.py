"""The `mouse` node: `/render/pointer` (and `/render/view`) to `/input/pose` (mapping.py)."""

from __future__ import annotations

from liquidlab.messages import Picked, Pose, topics
from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.scene import load_scene

from .mapping import LEFT, PointerMapping, parse_box, pick

REFRESH_S = 1.0  # the pose is re-sent this often, for subscribers that joined late


class MouseNode(Node):
    """Moves the scene's held containers (or only `target`) with the window's pointer: the one
    picked (the first, until a click on another picks it; `/input/picked` names it)."""

    kind = "mouse"
    parameters = (
        Param("scene", str, "launch/scenes/lab.toml", "scene file: the held container and its start"),
        Param("target", str, "", "the one container to move (empty: every held one, picked by a click)"),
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
        lo, hi = parse_box(self.params.box)
        p = self.params
        self.mappings = {
            c.name: PointerMapping(
                c.base,
                c.tilt_deg,
                lo,
                hi,
                p.metres_per_px,
                p.wheel_step,
                p.tilt_deg_per_px,
                max_tilt_deg=p.max_tilt_deg,
            )
            for c in (chosen if self.params.target else held)
        }
        self.centres_b = {c.name: geo.cavity(c).vertices.mean(0) for c in held}  # body frame, m
        self.target = chosen[0].name
        self.camera: tuple[Camera, int, int] | None = None  # the window's, once a view came
        self._buttons = 0
        self.pose = self.publisher(topics.POSE)
        self.picked = self.publisher(topics.PICKED)
        self.picked.publish(Picked(target=self.target))
        # Every pointer message: wheel steps are per message, and drags are deltas between them.
        self.subscribe(topics.POINTER, self.on_pointer, policy="all")
        self.subscribe(topics.VIEW, self.on_view)
        self.timer(REFRESH_S, self.send)

    def on_pointer(self, msg) -> None:
        if msg.buttons & LEFT and not self._buttons & LEFT:
            self._pick(msg.x, msg.y)
        self._buttons = msg.buttons
        try:
            changed = self.mappings[self.target].update(msg.x, msg.y, msg.buttons, msg.wheel, msg.keys)
        except ValueError as exc:
            self.count("rejected_pointer", f"{topics.POINTER.name}: {exc}")
            return
        if changed:
            self.send(self.target)

    def _pick(self, x: float, y: float) -> None:
        """A left press: the held container under the pointer becomes the one moved."""
        if self.camera is None or len(self.mappings) < 2:
            return
        centres = {n: m.centre(self.centres_b[n]) for n, m in self.mappings.items()}
        name = pick(x, y, *self.camera, centres)
        if name is not None and name != self.target:
            self.target = name
            self.mappings[name].release()
            self.picked.publish(Picked(target=name))
            self.log.info("picked %s", name)

    def on_view(self, msg) -> None:
        for mapping in self.mappings.values():
            mapping.set_view(msg.eye, msg.target, msg.fov_deg, msg.height)
        try:
            self.camera = (
                Camera(eye=msg.eye, target=msg.target, up=msg.up, fov_deg=msg.fov_deg),
                msg.width,
                msg.height,
            )
        except ValueError as exc:  # an eye on its target: no picking from that view
            self.count("rejected_view", f"{topics.VIEW.name}: {exc}")

    def send(self, name: str | None = None) -> None:
        """The pose of ``name``, or (the refresh, for late subscribers) of every container moved."""
        for n in [name] if name else self.mappings:
            position, orientation = self.mappings[n].pose()
            self.pose.publish(Pose(target=n, position=position, orientation=orientation))
