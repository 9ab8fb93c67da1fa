"""The `render` node: draws the newest state of every topic at a capped frame rate.

Only the latest message of each topic is kept (policy `latest`), so a slow frame skips states
instead of queueing them. Window mode shows the frame and publishes `/render/pointer`; headless
mode writes frames to a video or a PNG sequence. Both publish `/render/view` (latched: the
colour node places its side buffers by it) and `/render/stats`.

Nothing is drawn before the first `/liquid/containers`: a container is never shown as empty
glass because its level has not come yet.
Headless with ``lockstep``, the renderer paces the simulation (`runtime.lockstep`): frame k is
the state at simulated time k / fps, however long the machine takes to make it, and frame 0
waits until every lockstep node of the launch has published its starting state.

A headless renderer respawned in a launch goes on from its snapshot, saved after every frame:
the frame count, the pacer's tick, the stills written and the video's parts (``output``).
"""

from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np

from liquidlab.messages import Pointer, RenderFrame, RenderStats, View, topics
from liquidlab.nodes.render import gl
from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.render.controls import Controls, attach
from liquidlab.nodes.render.output import FrameLimit, is_video, join_videos, next_part, open_sink
from liquidlab.nodes.render.overlay import HelpOverlay, HelpState
from liquidlab.nodes.render.scene import Scene, config
from liquidlab.nodes.render.stats import FrameStats
from liquidlab.nodes.runtime.lockstep import Pacer, followers_from_env, ticks_by_frame
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.runtime.snapshot import Keeper, digest
from liquidlab.nodes.world.checks import comma_vector
from liquidlab.nodes.world.scene import scene_from_message

IDLE_FPS = 10.0  # frames per second of a still scene in a window (it still answers its events)
HEADLESS_IDLE_FPS = 2.0  # ... and headless with no video to feed (only the frame limit to watch)
FRAME_CATCH_UP = 6  # late frames made up back to back (100 ms at 60 fps: this VM stalls up to ~60 ms)
LOCKSTEP_CHECK_S = 0.2  # how often a lockstep renderer looks whether it can go on
WAITING_LOG_S = 5.0  # answers this late are logged (who is awaited), at most this often


def _vector(text: str, name: str) -> np.ndarray | None:
    return comma_vector(text, "x,y,z", f"render: parameter {name!r}") if text else None


def _same(a: tuple | None, b: tuple) -> bool:
    """Whether two argument tuples hold equal values (see `_equal`)."""
    return a is not None and _equal(a, b)


def _equal(x, y) -> bool:
    """Equal values: arrays by shape, dtype and content, lists, tuples and records (a message's
    structs, whose own == asks an array for one truth value) item by item."""
    if x is y:
        return True
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return (
            isinstance(x, np.ndarray)
            and isinstance(y, np.ndarray)
            and x.shape == y.shape
            and x.dtype == y.dtype
            and np.array_equal(x, y)
        )
    if isinstance(x, (list, tuple)):
        return type(x) is type(y) and len(x) == len(y) and all(map(_equal, x, y))
    if isinstance(x, msgspec.Struct):
        return type(x) is type(y) and all(_equal(getattr(x, f), getattr(y, f)) for f in x.__struct_fields__)
    return x == y


@dataclass
class Progress:
    """What a respawned headless renderer goes on from (its snapshot, saved after each frame)."""

    frames: int = 0  # frames written
    tick: int = 0  # the pacer's ticks sent (lockstep)
    elapsed_s: float = 0.0  # wall time since the first frame
    stills: list[str] = field(default_factory=list)  # the still files written
    parts: list[tuple[str, int]] = field(default_factory=list)  # the video's (file, first frame), the last now


class RenderNode(Node):
    kind = "render"
    parameters = (
        Param(
            "mode",
            str,
            "auto",
            "window, headless, or auto (a window when there is a display)",
            choices=("window", "headless", "auto"),
        ),
        Param("width", int, 1280, "frame width (pixels)", minimum=16),
        Param("height", int, 720, "frame height (pixels)", minimum=16),
        Param("out", str, "", "headless output: a video (.mp4) or a PNG pattern (frame_%04d.png)"),
        Param("frames", int, 0, "stop after this many frames (0: no limit)", minimum=0),
        Param(
            "seconds", float, 0.0, "stop after this many seconds, simulated ones in lockstep (0: no limit)", minimum=0.0
        ),
        Param("fps", float, 60.0, "frame rate cap", minimum=1.0),
        Param("config", str, "full", "wire | glass | full (the seed's table 4.1)", choices=("wire", "glass", "full")),
        Param("eye", str, "", "camera eye x,y,z (m)"),
        Param("target", str, "", "camera target x,y,z (m)"),
        Param("fov_deg", float, 45.0, "vertical field of view"),
        Param("stills", str, "", "also save a still every `still_every` s to this PNG pattern (still_%02d.png)"),
        Param("still_every", float, 5.0, "seconds between stills", minimum=0.1),
        Param("progress", bool, False, "log simulated time, fps and volumes every second"),
        Param(
            "redraw",
            bool,
            False,
            "draw every frame, a still scene's too (to measure the frame rate, as the thesis did)",
        ),
        Param(
            "lockstep",
            bool,
            False,
            "headless: pace the simulation, each frame 1/fps of simulated "
            "time (publishes /clock; waits for the launch's lockstep nodes)",
        ),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        p = self.params
        camera = Camera(
            **{
                k: v
                for k, v in (("eye", _vector(p.eye, "eye")), ("target", _vector(p.target, "target")))
                if v is not None
            },
            fov_deg=p.fov_deg,
        )
        self.surface = gl.create(p.mode, p.width, p.height)
        if p.lockstep and self.surface.mode != "headless":
            self.surface.close()
            raise ValueError("render: parameter 'lockstep': a window runs in real time; lockstep needs mode=headless")
        self.scene = Scene(self.surface.ctx, p.width, p.height, config(p.config), camera)
        self.controls = Controls(camera)
        self.help: HelpOverlay | None = None  # a window's
        self.help_state = HelpState(time.monotonic())
        self._drawn_help: bool | None = None
        if self.surface.window is not None:
            attach(self.surface.window, self.controls)
            self.help = HelpOverlay(self.surface.ctx)
            # the mouse's pick, named in the title: which container a drag moves
            self.subscribe(topics.PICKED, lambda m: self.surface.set_title(f"liquidlab: moving {m.target}"))
        for pattern in (p.out, p.stills):
            if pattern:
                Path(pattern).parent.mkdir(parents=True, exist_ok=True)
        progress = self._open_output()
        self.pacer = Pacer(self, followers_from_env(self.name)) if p.lockstep else None
        if self.pacer is None:
            self.limit = FrameLimit(p.frames or None, p.seconds or None)
        else:  # simulated seconds: a number of frames
            frames = [n for n in (p.frames, round(p.seconds * p.fps)) if n]
            self.limit = FrameLimit(min(frames) if frames else None)
            self.pacer.tick = progress.tick  # the followers worked it: they answer it again
        self.limit.resume(progress.frames, progress.elapsed_s)
        self.frame_stats = FrameStats()
        self.view_pub = self.publisher(topics.VIEW)
        self.stats_pub = self.publisher(topics.STATS)
        self.pointer_pub = self.publisher(topics.POINTER)
        self.frame_pub = self.publisher(topics.FRAME)
        self._named: set[str] = set()
        self._given: dict[tuple, tuple] = {}  # (update, container) -> the arguments last given
        self._last_view = None
        self._last_pointer = None
        self.subscribe(topics.SCENE, self.on_scene)
        self.subscribe(topics.PARTICLES, lambda m: self._update(self.scene.update_particles, m.positions, m.colours))
        self.stills: list[str] = progress.stills
        self._next_still = len(self.stills) * p.still_every
        self._containers = None
        self._scene_rate = None
        self._dirty = True
        self._drawn_states = None
        self._drawn_camera = None
        self._image = None
        self.subscribe(topics.CONTAINERS, self._keep_containers, policy="latest")
        self._still_since = time.monotonic()
        self._waiting_logged = 0.0
        if self.pacer is None:
            # A slow frame (the cores are shared) is made up, so the rate and a video's timing hold.
            self._frame_timer = self.timer(1.0 / p.fps, self.frame, catch_up=FRAME_CATCH_UP)
        else:
            self.pacer.on_answer = self.advance
            self._frame_timer = self.timer(LOCKSTEP_CHECK_S, self._check_lockstep)
        self.timer(1.0, self.publish_stats)

    def on_scene(self, msg) -> None:
        try:
            spec = scene_from_message(msg.to_plain())
        except ValueError as exc:
            self.count("rejected_scenes", str(exc))
            return
        self._update(self.scene.update_scene, spec)
        self._scene_rate = spec.world.rate_hz
        if self.pacer is not None and self.pacer.rate_hz is None:
            self.pacer.rate_hz = spec.world.rate_hz
            self.publish_view()  # the colour node places its side buffers by it, before frame 0
        for c in spec.containers:  # one subscription per container: `latest` keeps each one's newest
            if c.name in self._named:
                continue
            self._named.add(c.name)
            name = c.name
            self.subscribe(
                topics.SURFACE.of(name),
                lambda m, n=name: self._update(self.scene.update_surface, n, m.rgba, m.mask, m.origin, m.spacing),
            )
            self.subscribe(
                topics.RIPPLES.of(name),
                lambda m, n=name: self._update(self.scene.update_ripples, n, m.heights, m.origin, m.spacing),
            )
            if self.params.config == "full" and spec.colour.sides == "dcs":
                self.subscribe(
                    topics.SIDE.of(name),
                    lambda m, n=name: self._update(
                        self.scene.update_side, n, m.axis, m.origin, m.width, m.top_y, m.spacing, m.rgba
                    ),
                )
            if self.params.config == "full" and spec.colour.sides == "volume":
                self.subscribe(
                    topics.VOLUME.of(name),
                    lambda m, n=name: self._update(self.scene.update_volume, n, m.rgba, m.mask, m.origin, m.spacing),
                )

    def ready(self) -> bool:
        """Whether there is a state to draw: the scene and the containers' levels (in lockstep,
        also every follower's starting outputs)."""
        if self._containers is None or self._scene_rate is None:
            return False
        return self.pacer is None or (self.pacer.rate_hz is not None and not self.pacer.waiting_for())

    def advance(self) -> None:
        """Lockstep: the next tick, or the frame once its last tick is answered, as far as the
        answers in hand allow (called on each answer and by a timer)."""
        while self.executor.running and self.ready():
            if self.pacer.tick < ticks_by_frame(self.limit.count, self.pacer.rate_hz, self.params.fps):
                self.pacer.send_tick()
                return
            self.frame()

    def _check_lockstep(self) -> None:
        now = time.monotonic()
        if self.pacer.late_s() > WAITING_LOG_S and now - self._waiting_logged > WAITING_LOG_S:
            self._waiting_logged = now
            self.log.info(
                "lockstep: waiting for %s (tick %d) for %.0f s",
                ", ".join(self.pacer.waiting_for()),
                self.pacer.tick,
                self.pacer.late_s(),
            )
        self.advance()

    def frame(self) -> None:
        if self.surface.should_close():
            self.stop()
            return
        if not self.ready():
            self.surface.poll()
            return
        if not self.limit.take():
            self.stop()
            return
        start = time.perf_counter()
        window = self.surface.window is not None
        camera = self._camera_key()
        helping = window and self.help_state.shown(self.controls.help_presses, time.monotonic())
        redraw = self.params.redraw or self._dirty or camera != self._drawn_camera or helping != self._drawn_help
        if redraw:  # a still scene is not drawn again
            self._dirty, self._drawn_camera, self._drawn_help = False, camera, helping
            self.scene.render(self.surface.ctx.screen if window else None)
            if helping and self.help is not None:
                self.help.draw(self.surface.ctx.screen)
            if window:
                self.surface.swap()
            else:
                self.surface.ctx.finish()
            self._image = None
        elif window:
            self.surface.poll()
        if self.pacer is None:
            self._pace(redraw)
        if self.sink is not None or self.params.stills:
            if self._image is None:
                self._image = self.scene.read()
            if self.sink is not None:
                self.sink.write(self._image)  # the video keeps its frame rate through still spells
            self._still(self._image)
            self.keeper.save()
        self.frame_stats.add(start, time.perf_counter())
        if redraw:  # which simulation tick a new frame shows: what the lab benchmark's latency uses
            self.frame_pub.publish(
                RenderFrame(frame=self.limit.count, containers_tick=self._containers.tick if self._containers else 0)
            )
        self.publish_view()
        if window:
            self.publish_pointer()

    def _keep_containers(self, msg) -> None:
        self._containers = msg
        key = [(c.name, tuple(c.base), tuple(c.orientation), c.level_y, c.volume) for c in msg.containers]
        if key != self._drawn_states:  # the liquid's keep-alive of a still scene draws nothing new
            self._drawn_states = key
            self._update(self.scene.update_containers, msg.containers)

    def _seconds(self) -> float:
        """Seconds since the first frame: of simulated time in lockstep, else of wall time."""
        if self.pacer is not None:
            return (self.limit.count - 1) / self.params.fps
        return self.limit.elapsed_s()

    def _open_output(self) -> Progress:
        """The headless output, and what this renderer goes on from: where its snapshot left
        off if it was respawned, else the start."""
        p, headless = self.params, self.surface.mode == "headless"
        self.keeper = Keeper(self, self._progress)
        context = digest({k: getattr(p, k) for k in ("out", "stills", "fps", "width", "height", "lockstep")})
        found = self.keeper.restore(context) if headless and (p.out or p.stills) else None  # else nothing to go on with
        progress = found[0] if found else Progress(parts=[(p.out, 0)])
        self._saved_frames = progress.frames
        self.parts = progress.parts
        if found and p.out and is_video(p.out):
            self.parts = next_part(p.out, self.parts, progress.frames)
        self.sink = open_sink(self.parts[-1][0], p.fps, progress.frames) if p.out and headless else None
        return progress

    def _progress(self) -> tuple[Progress, int] | None:
        """The snapshot, after a new frame."""
        if self.limit.count == self._saved_frames:
            return None
        self._saved_frames = self.limit.count
        tick = self.pacer.tick if self.pacer is not None else 0
        progress = Progress(self.limit.count, tick, self.limit.elapsed_s(), list(self.stills), list(self.parts))
        return progress, self.limit.count

    def _still(self, image) -> None:
        now = self._seconds()
        if not self.params.stills or now < self._next_still:
            return
        self._next_still = now + self.params.still_every
        from PIL import Image  # only nodes asked for stills pay for the import

        path = self.params.stills % len(self.stills)
        Image.fromarray(image).save(path)
        self.stills.append(path)

    def _pace(self, redraw: bool) -> None:
        """Full frame rate while anything changes; after a still second, IDLE_FPS in a window,
        HEADLESS_IDLE_FPS headless, unless frames are being written (a video keeps its rate)."""
        now = time.monotonic()
        if redraw:
            self._still_since = now
        still = self.sink is None and now - self._still_since > 1.0
        idle_fps = IDLE_FPS if self.surface.window is not None else HEADLESS_IDLE_FPS
        self.retime(self._frame_timer, 1.0 / (idle_fps if still else self.params.fps))

    def _camera_key(self) -> tuple:
        cam = self.scene.camera
        return (tuple(cam.eye), tuple(cam.target), tuple(cam.up), cam.fov_deg)

    def _update(self, method, *args) -> None:
        """Hand a message's data to the scene; bad data is counted and the last good state kept.

        Data equal to what the scene already has (a publisher's keep-alive of a still scene)
        changes nothing: no upload, no redraw, no return to the full frame rate.
        """
        key = (method.__name__, args[0] if args and isinstance(args[0], str) else None)
        if _same(self._given.get(key), args):
            return
        try:
            method(*args)
        except ValueError as exc:
            self.count("rejected_updates", str(exc))
            return
        self._given[key] = args
        self._dirty = True
        if self.pacer is None:
            self.retime(self._frame_timer, 1.0 / self.params.fps)

    def publish_view(self) -> None:
        cam = self.scene.camera
        w, h = (
            self.surface.ctx.screen.viewport[2:]
            if self.surface.window is not None
            else (self.params.width, self.params.height)
        )
        key = (tuple(cam.eye), tuple(cam.target), tuple(cam.up), cam.fov_deg, w, h)
        if key != self._last_view:
            self._last_view = key
            self.view_pub.publish(
                View(
                    eye=cam.eye.copy(),
                    target=cam.target.copy(),
                    up=cam.up.copy(),
                    fov_deg=cam.fov_deg,
                    width=int(w),
                    height=int(h),
                )
            )

    def publish_pointer(self) -> None:
        fields = self.controls.pointer.fields()
        if fields != self._last_pointer:
            self._last_pointer = fields
            self.pointer_pub.publish(Pointer(**fields))
            self.controls.pointer.take_wheel()

    def publish_stats(self) -> None:
        s = self.frame_stats.summary()
        self.stats_pub.publish(
            RenderStats(
                fps=s["fps"], frame_ms_p50=s["frame_ms_p50"], frame_ms_p99=s["frame_ms_p99"], frames=self.limit.count
            )
        )
        if self.params.progress and self._containers is not None:
            rate = self._scene_rate or 1.0
            volumes = ", ".join(f"{c.name} {c.volume * 1e6:.0f} mL" for c in self._containers.containers)
            self.log.info(
                "t = %.1f s simulated, %.0f fps (frame %.1f ms p50), %s",
                self._containers.tick / rate,
                s["fps"],
                s["frame_ms_p50"],
                volumes,
            )

    def on_shutdown(self) -> None:
        self.publish_stats()  # the frames written in the end (a launch's progress bar)
        if self.sink is not None:
            self.sink.close()
            if len(self.parts) > 1:
                self._join()
            self.log.info("wrote %d frames to %s", self.limit.count, self.params.out)
        if self.stills:
            self.log.info("stills: %s", ", ".join(self.stills))
        self.surface.close()

    def _join(self) -> None:
        """The video's parts, one per life of this renderer, into the one file asked for."""
        try:
            joined = join_videos(self.parts, self.params.out, self.params.fps)
        except (OSError, subprocess.CalledProcessError) as exc:
            why = exc.stderr.decode(errors="replace").strip() if isinstance(exc, subprocess.CalledProcessError) else exc
            files = ", ".join(f for f, _ in self.parts)
            self.log.error("could not join %s into %s (kept): %s", files, self.params.out, why)
            return
        self.log.info("joined the video's %d parts (the renderer was respawned)", joined)
        self.parts = [(self.params.out, 0)]
