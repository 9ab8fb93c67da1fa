"""The lab drawn with moderngl: glass containers, the liquid, particles, floor and faucets.

The scene knows nothing of the transport: `update_*` take plain numpy data shaped like the
message fields, `render()` draws one frame, `read()` returns it. Drawing follows the seed's
painter's order (3.2.2): per container, far to near, its back faces, then its liquid (the
surface, then the front side faces), then its front faces; a container dipped into another
is drawn nested inside that one's passes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import moderngl
import numpy as np

from liquidlab.nodes.colour.side import fragments as side_fragments
from liquidlab.nodes.world import geometry

from . import mesh, programs
from .camera import Camera
from .container import ContainerModel
from .layers import SideLayer, SurfaceLayer, VolumeLayer, checked

_FACE_FMT = ("3f 4f", "in_pos", "in_rgba")
_SIDE_FMT = ("3f 2f 1f", "in_pos", "in_uv", "in_shade")
SIDE_SHADE = 0.2  # how much darker a plain side face gets as it turns edge-on
MAX_PLANES = 64  # as in shaders/surface.glsl and volume.glsl: the most cap edges or body faces
VOLUME_MAX_STEPS = 512  # ray-march steps at most (a body 512 voxels across)
MAX_GUESTS = 4  # as in shaders/volume.glsl: the guests whose solids stop a volume's rays


@dataclass(frozen=True)
class RenderConfig:
    """How the scene is drawn; the three presets of the seed's table 4.1 are in CONFIGS.

    containers : "wire" (edges only) or "glass" (surface models, view-dependent opacity).
    sides : the liquid's side faces: "none", "plain" (the liquid's mean colour) or "texture"
        (side colour: the body ray-marched through its volume field where one has come,
        DESIGN 4.3, else the DCS buffer fragments, else plain).
    opacity_min, opacity_max : glass opacity face-on and at a grazing angle.
    particle_size : sprite diameter (m).
    ripple_stride : a rippling surface is drawn from every n-th node of its grid.
    volume_sigma : the liquid's extinction (1/m) when ray-marched: 1/sigma of liquid covers 63 %.
    volume_step : the ray-march's step, in voxels.
    """

    containers: str = "glass"
    sides: str = "texture"
    opacity_min: float = 0.06
    opacity_max: float = 0.6
    glass_rgb: tuple = (0.82, 0.9, 1.0)
    wire_rgba: tuple = (0.85, 0.9, 1.0, 1.0)
    opaque_rgba: tuple = (0.55, 0.56, 0.6, 1.0)
    faucet_rgba: tuple = (0.6, 0.6, 0.65, 1.0)
    background: tuple[float, float, float] = (0.1, 0.11, 0.14)
    particle_size: float = 0.005
    ripple_stride: int = 4
    floor: bool = True
    volume_sigma: float = 40.0
    volume_step: float = 2.0

    def __post_init__(self) -> None:
        if self.containers not in ("wire", "glass"):
            raise ValueError(f"render containers: expected 'wire' or 'glass', got {self.containers!r}")
        if self.sides not in ("none", "plain", "texture"):
            raise ValueError(f"render sides: expected 'none', 'plain' or 'texture', got {self.sides!r}")
        if not 0.0 <= self.opacity_min <= self.opacity_max <= 1.0:
            raise ValueError(f"render opacity: need 0 <= min <= max <= 1, got {self.opacity_min}, {self.opacity_max}")


CONFIGS = {
    "wire": RenderConfig(containers="wire", sides="none"),  # the seed's conventional model
    "glass": RenderConfig(sides="plain"),  # proposed model 1
    "full": RenderConfig(),  # proposed model 2: side colour
}


def config(name: str, **overrides: Any) -> RenderConfig:
    """A preset of CONFIGS by name, with fields replaced by `overrides`."""
    if name not in CONFIGS:
        raise ValueError(f"render config: expected one of {sorted(CONFIGS)}, got {name!r}")
    return replace(CONFIGS[name], **overrides)


def _guest_planes(guests: list[ContainerModel]) -> tuple[np.ndarray, np.ndarray]:
    """The first MAX_GUESTS guests' outer solids for volume.glsl: their planes one after another
    (MAX_PLANES, 4) float32 as normal, offset (the planes past MAX_PLANES dropped: a solid cut
    short is larger), and where each guest's end (MAX_GUESTS,) int32."""
    planes = np.zeros((MAX_PLANES, 4), np.float32)
    ends = np.zeros(MAX_GUESTS, np.int32)
    used = 0
    for g, guest in enumerate(guests[:MAX_GUESTS]):
        normals, offsets = guest.shell_planes()
        kept = min(len(normals), MAX_PLANES - used)
        planes[used : used + kept] = np.c_[normals, offsets][:kept]
        used += kept
        ends[g] = used
    return planes, ends


def _uniform(prog: moderngl.Program, name: str) -> moderngl.Uniform:
    """The uniform `name` of `prog`."""
    return prog[name]  # type: ignore[return-value]  # moderngl's stubs: any kind of member


def _shade(cos: np.ndarray) -> np.ndarray:
    """Brightness of liquid side faces: 1 face-on, darker edge-on, so the body reads as solid."""
    return 1.0 - SIDE_SHADE * (1.0 + cos)


class _Stream:
    """Vertices gathered for one frame, uploaded in one write, drawn in ranges."""

    def __init__(self, ctx: moderngl.Context, prog: moderngl.Program, fmt: tuple) -> None:
        self.ctx, self.prog, self.fmt = ctx, prog, fmt
        self.width = sum(int(p[0]) for p in fmt[0].split())
        self.buffer: moderngl.Buffer | None = None
        self.vao: moderngl.VertexArray | None = None
        self.chunks: list[np.ndarray] = []
        self.count = 0

    def add(self, data: np.ndarray) -> tuple[int, int]:
        """Queue vertices (k, width); returns their (first, count) in this frame's upload."""
        first = self.count
        self.chunks.append(np.asarray(data, dtype=np.float32).reshape(-1, self.width))
        self.count += len(self.chunks[-1])
        return first, len(self.chunks[-1])

    def upload(self) -> None:
        if not self.chunks:
            return
        data = np.concatenate(self.chunks).tobytes()
        if self.buffer is None or self.buffer.size < len(data):
            self.release()
            self.buffer = self.ctx.buffer(reserve=max(2 * len(data), 1 << 16), dynamic=True)
            self.vao = self.ctx.vertex_array(self.prog, [(self.buffer, *self.fmt)])
        self.buffer.write(data)
        self.chunks, self.count = [], 0

    def draw(self, mode: int, first: int, count: int) -> None:
        if count:
            assert self.vao is not None  # upload() made it for these vertices
            self.vao.render(mode, vertices=count, first=first)

    def release(self) -> None:
        for obj in (self.vao, self.buffer):
            if obj is not None:
                obj.release()


class Scene:
    """GPU resources and the drawing of one view of the lab.

    Parameters
    ----------
    ctx : moderngl.Context
        From `gl.create`.
    width, height : int
        Size in pixels of the scene's own framebuffer (what `read()` returns).
    config : str or RenderConfig
        "wire", "glass", "full", or a RenderConfig.
    camera : Camera, optional
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        width: int,
        height: int,
        config: str | RenderConfig = "full",
        camera: Camera | None = None,
    ) -> None:
        self.ctx, self.width, self.height = ctx, int(width), int(height)
        self.config = CONFIGS[config] if isinstance(config, str) else config
        self.camera = camera or Camera()
        self.fbo = ctx.simple_framebuffer((self.width, self.height))
        self._target = self.fbo
        self.prog = {n: programs.load(ctx, n) for n in ("faces", "surface", "side", "points", "floor", "volume")}
        self._faces = _Stream(ctx, self.prog["faces"], _FACE_FMT)
        self._sides = _Stream(ctx, self.prog["side"], _SIDE_FMT)
        self._bodies = _Stream(ctx, self.prog["volume"], ("3f", "in_pos"))
        self._points = _Stream(ctx, self.prog["points"], _FACE_FMT)
        self._caps = _Stream(ctx, self.prog["surface"], ("2f", "in_ij"))
        self._grids: dict[tuple, moderngl.VertexArray] = {}
        self._floor = self._floor_vao()
        self._background_fbo: moderngl.Framebuffer | None = None
        self._background_key: tuple | None = None
        self.containers: dict[str, ContainerModel] = {}
        self.surfaces: dict[str, SurfaceLayer] = {}
        self.side_layers: dict[str, SideLayer] = {}
        self.volume_layers: dict[str, VolumeLayer] = {}
        self._states: dict[str, Any] = {}
        self._particles = np.zeros((0, 7), np.float32)
        self._faucets = np.zeros((0, 7), np.float32)
        self.floor_y = 0.0

    # --- updates -----------------------------------------------------------------------

    def update_scene(self, spec) -> None:
        """Take the scene (a `launch.scene.SceneSpec`): container shapes, faucets, floor."""
        self.containers = {c.name: ContainerModel.from_spec(c) for c in spec.containers}
        self.floor_y = float(spec.world.floor_y)
        self.set_faucets([f.position for f in spec.faucets])
        for name, state in self._states.items():
            if name in self.containers:
                self.containers[name].set_state(state)

    def add_container(self, model: ContainerModel) -> None:
        """Add or replace one container (for shapes built by hand rather than from a scene)."""
        self.containers[model.name] = model

    def update_containers(self, states) -> None:
        """Take `/liquid/containers`: its ContainerState records (what is drawn of them: `base`,
        `orientation` [w, x, y, z], `volume`, `level_y`, `dipped_in`)."""
        for state in states:
            name = state.name
            if not isinstance(name, str):
                raise ValueError(f"/liquid/containers name: expected a string, got {name!r}")
            if name in self.containers:
                self.containers[name].set_state(state)
            self._states[name] = state  # kept for a scene that arrives later

    def update_particles(self, positions, colours) -> None:
        """Take `/liquid/particles`: positions (N, 3) m, colours (N, 4) RGBA."""
        if np.size(positions) == 0 and np.size(colours) == 0:  # nothing in flight
            self._particles = np.zeros((0, 7), np.float32)
            return
        p = checked(positions, (None, 3), "/liquid/particles positions")
        c = checked(colours, (len(p), 4), "/liquid/particles colours")
        self._particles = np.hstack([p, c]).astype(np.float32)

    def update_surface(self, name: str, rgba, mask, origin, spacing) -> None:
        """Take `/colour/surface/NAME` (see `SurfaceLayer.set_colour`)."""
        self._surface(name).set_colour(name, rgba, mask, origin, spacing)

    def update_ripples(self, name: str, heights, origin, spacing) -> None:
        """Take `/liquid/ripples/NAME`: heights (ny, nx) m over the level, grid origin, spacing."""
        self._surface(name).set_ripples(name, heights, origin, spacing)

    def update_side(self, name: str, axis, origin, width, top_y, spacing, rgba) -> None:
        """Take `/colour/side/NAME` (see `SideLayer.set_colour`)."""
        if name not in self.side_layers:
            self.side_layers[name] = SideLayer(self.ctx)
        self.side_layers[name].set_colour(name, axis, origin, width, top_y, spacing, rgba)

    def update_volume(self, name: str, rgba, mask, origin, spacing) -> None:
        """Take `/colour/volume/NAME` (see `VolumeLayer.set_colour`)."""
        if name not in self.volume_layers:
            self.volume_layers[name] = VolumeLayer(self.ctx)
        self.volume_layers[name].set_colour(name, rgba, mask, origin, spacing)

    def set_faucets(self, positions) -> None:
        """Faucets as small opaque boxes hanging at `positions` (K, 3) m."""
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (0, 2) for z in (-1, 1)]) * 0.012
        verts, faces, _ = geometry.hull_faces(corners)
        box = geometry.Polyhedron(verts, tuple(faces))
        tris, _ = mesh.fan(box, range(len(box.faces)))
        boxes = [tris + np.asarray(p, float) for p in positions]
        tris = np.concatenate(boxes) if boxes else np.zeros((0, 3))
        self._faucets = np.hstack([tris, np.tile(self.config.faucet_rgba, (len(tris), 1))]).astype(np.float32)

    def _surface(self, name: str) -> SurfaceLayer:
        if name not in self.surfaces:
            self.surfaces[name] = SurfaceLayer(self.ctx)
        return self.surfaces[name]

    # --- drawing ----------------------------------------------------------------------

    def render(self, target: moderngl.Framebuffer | None = None) -> None:
        """Draw one frame into `target` (default: the scene's own framebuffer)."""
        self._target = target = target or self.fbo
        w, h = target.viewport[2:]
        eye, mvp = self.camera.eye, self.camera.matrix(w / h).T.astype("f4").tobytes()
        for prog in self.prog.values():
            _uniform(prog, "mvp").write(mvp)
        # Sprite diameter in pixels at 1 m; the shader divides by the distance.
        pixels_per_m = h / 2 * self.camera.projection(w / h)[1, 1]
        _uniform(self.prog["points"], "size").value = self.config.particle_size * pixels_per_m
        ops = self._opaque_ops()
        for group in self._groups(eye):
            split = {m.name: m.shell_faces(eye) for m in group}
            host, guests = group[0], group[1:]
            ops += self._shell_ops(host, split[host.name], back=True)
            ops += self._behind_guests(host, eye, guests)
            ops += [op for m in guests for op in self._shell_ops(m, split[m.name], back=True)]
            # the guests' liquid first: it lies inside the host's, which is then blended over
            # it (seen through clear water, hidden by an opaque one)
            ops += [op for m in [*guests, host] for op in self._liquid_ops(m, eye, group)]
            ops += [op for m in reversed(group) for op in self._shell_ops(m, split[m.name], back=False)]
        for stream in (self._faces, self._sides, self._points, self._caps, self._bodies):
            stream.upload()
        self.ctx.enable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self._background(target)
        target.use()
        for op in ops:
            op()
        target.depth_mask = True
        self.ctx.polygon_offset = 0.0, 0.0

    def read(self, components: int = 3) -> np.ndarray:
        """The last frame as (h, w, components) uint8, row 0 at the top."""
        target = self._target
        w, h = target.viewport[2:]
        data = target.read(viewport=target.viewport, components=components)
        return np.frombuffer(data, np.uint8).reshape(h, w, components)[::-1]

    def _groups(self, eye: np.ndarray) -> list[list[ContainerModel]]:
        """Containers far to near, grouped under the host each is dipped into (nested dips go
        to the outermost host; a cycle of bad `dipped_in` names is cut where it closes)."""
        models = [self.containers[n] for n in sorted(self.containers)]
        centres = np.array([m.centre for m in models]).reshape(-1, 3)
        order = [models[k] for k in mesh.far_to_near(centres, eye)]

        def root(m: ContainerModel) -> str:
            seen = {m.name}
            while m.dipped_in in self.containers and m.dipped_in not in seen:
                m = self.containers[m.dipped_in]
                seen.add(m.name)
            return m.name

        roots = {m.name: root(m) for m in order}
        # Inside a cycle no root is its own root: then each container stands alone.
        roots = {n: r if roots[r] == r else n for n, r in roots.items()}
        return [
            [h] + [m for m in order if roots[m.name] == h.name and m is not h] for h in order if roots[h.name] == h.name
        ]

    def _faces_op(
        self, data: np.ndarray, mode: int = moderngl.TRIANGLES, depth_write: bool = True, offset: bool = False
    ) -> Callable[[], None]:
        first, count = self._faces.add(data)

        def op() -> None:
            self._target.depth_mask = depth_write
            # Front glass may lie in the plane of the liquid's sides (thickness 0): pull it forward.
            self.ctx.polygon_offset = (-1.0, -1.0) if offset else (0.0, 0.0)
            self._faces.draw(mode, first, count)

        return op

    def _background(self, target: moderngl.Framebuffer) -> None:
        """Start the frame from the background and floor (colour and depth), drawn again only
        when the view changes: the floor covers most of the screen, and on llvmpipe drawing
        it costs about four times as much as copying it."""
        size = target.viewport[2:]
        cam = self.camera
        key = (
            size,
            cam.eye.tobytes(),
            cam.target.tobytes(),
            cam.up.tobytes(),
            cam.fov_deg,
            self.floor_y,
            self.config.floor,
            self.config.background,
        )
        if key != self._background_key:
            if self._background_fbo is None or self._background_fbo.size != size:
                if self._background_fbo is not None:
                    self._background_fbo.release()
                self._background_fbo = self.ctx.simple_framebuffer(size)
            self._background_fbo.use()
            self._background_fbo.clear(*self.config.background, 1.0)
            if self.config.floor:
                self._draw_floor(size[0] / size[1])
            self._background_key = key
        assert self._background_fbo is not None  # made for the first key
        self.ctx.copy_framebuffer(target, self._background_fbo)

    def _opaque_ops(self) -> list[Callable[[], None]]:
        ops = []
        if len(self._faucets):
            ops.append(self._faces_op(self._faucets))
        if len(self._particles):
            first, count = self._points.add(self._particles)
            ops.append(lambda: self._points.draw(moderngl.POINTS, first, count))
        return ops

    def _shell_ops(self, model: ContainerModel, split: tuple, back: bool) -> list:
        """The container's back or front faces (`split` from `shell_faces`), or its edges."""
        shell = model.world()[1]
        if self.config.containers == "wire":
            if back:
                return []
            lines = shell.vertices[shell.edges.ravel()]
            return [self._faces_op(np.hstack([lines, np.tile(self.config.wire_rgba, (len(lines), 1))]), moderngl.LINES)]
        back_faces, front_faces, cos = split
        tris, owner = mesh.fan(shell, back_faces if back else front_faces)
        if not len(tris):
            return []
        if model.transparent:
            alpha = mesh.opacity(cos[owner], self.config.opacity_min, self.config.opacity_max)
            rgba = np.c_[np.tile(self.config.glass_rgb, (len(tris), 1)), alpha]
        else:
            rgba = np.tile(self.config.opaque_rgba, (len(tris), 1))
        return [self._faces_op(np.hstack([tris, rgba]), depth_write=not model.transparent, offset=not back)]

    def _liquid_ops(self, model: ContainerModel, eye: np.ndarray, group: list[ContainerModel]) -> list:
        """The draws of a container's liquid; ``group``: its dipping group (`_groups`), whose
        members dipped in it stop the rays of its volume."""
        body = model.liquid()
        if body is None:
            return []
        layer = self.surfaces.get(model.name)
        plain = self._plain(model)
        if layer is not None and layer.ready:
            ops = [self._surface_op(model, body, layer, plain)]
        else:
            assert body.cap is not None  # the liquid body, its cavity clipped at the level, has its surface
            cap, _ = mesh.fan(body, [body.cap])
            ops = [self._faces_op(np.hstack([cap, np.tile(plain, (len(cap), 1))]))]
        if self.config.sides == "none" or not model.transparent:
            return ops
        volume = self.volume_layers.get(model.name)
        if self.config.sides == "texture" and volume is not None and volume.ready:
            guests = [g for g in group if g.dipped_in == model.name]
            return [self._volume_op(model, body, volume, eye, guests)]
        front, cos = model.front_sides(eye)
        side = self.side_layers.get(model.name)
        if not len(front):
            return ops
        if self.config.sides == "plain" or side is None or not side.ready:
            return ops + [self._plain_faces_op(body, front, cos, plain)]
        first, count = self._sides.add(self._side_vertices(model, side, eye, cos))

        def draw_sides() -> None:
            self._target.depth_mask = True
            self.ctx.polygon_offset = 0.0, 0.0
            side.texture.use(0)
            _uniform(self.prog["side"], "side").value = 0
            self._sides.draw(moderngl.TRIANGLES, first, count)

        return ops + [draw_sides]

    def _behind_guests(self, model: ContainerModel, eye: np.ndarray, guests: list[ContainerModel]) -> list:
        """The draws of a host's liquid behind the containers dipped in it, made before theirs,
        so that an empty cup dipped in shows the liquid below it, not the floor: in volume
        mode the rays that meet a guest, from where they leave its outer solid; else the
        body's back faces in its plain colour (hidden by the surface and front sides but
        where a guest cut its hole)."""
        dipped = [g for g in guests if g.dipped_in == model.name]
        body = model.liquid()
        if not dipped or body is None or self.config.sides == "none" or not model.transparent:
            return []
        volume = self.volume_layers.get(model.name)
        if self.config.sides == "texture" and volume is not None and volume.ready:
            return [self._volume_op(model, body, volume, eye, dipped, segment=0)]
        back, cos = model.back_sides(eye)
        if not len(back):
            return []
        # shaded as a face turned towards the eye is; no depth written, which would hide the guests
        return [self._plain_faces_op(body, back, -cos, self._plain(model), depth_write=False)]

    def _plain(self, model: ContainerModel) -> tuple:
        """The liquid's plain colour: its surface's mean, or its scene colour before one came."""
        layer = self.surfaces.get(model.name)
        return layer.plain if layer is not None and layer.plain is not None else model.colour

    def _plain_faces_op(self, body, faces, cos: np.ndarray, plain, depth_write: bool = True) -> Callable[[], None]:
        """The body's ``faces`` in the ``plain`` colour, each shaded by its cos theta (``cos``,
        one per face of the body)."""
        tris, owner = mesh.fan(body, faces)
        rgba = np.tile(plain, (len(tris), 1))
        rgba[:, :3] *= _shade(cos[owner])[:, None]
        return self._faces_op(np.hstack([tris, rgba]), depth_write=depth_write)

    def _volume_op(
        self, model: ContainerModel, body, volume: VolumeLayer, eye: np.ndarray, guests: list, segment: int = 1
    ) -> Callable[[], None]:
        """The liquid body ray-marched through its volume field, from its front faces (the
        surface among them: from above, the plume is seen through it). ``segment`` 1: a ray
        stops where it enters a guest's outer solid, in front of the guest (drawn before);
        0: only the rays that meet a guest, from where they leave it (drawn before the guest,
        writing no depth, which would hide it)."""
        front, normals, offsets = model.body_planes(eye)
        tris, _ = mesh.fan(body, front)
        first, count = self._bodies.add(tris)
        planes = np.zeros((MAX_PLANES, 4), np.float32)
        kept = min(len(normals), MAX_PLANES)  # a body of more faces is cut by its first MAX_PLANES
        planes[:kept] = np.c_[normals, offsets][:kept]
        prog = self.prog["volume"]
        guest_planes, guest_ends = _guest_planes(guests)

        def op() -> None:
            self._target.depth_mask = segment == 1
            self.ctx.polygon_offset = 0.0, 0.0
            assert volume.texture is not None  # ready
            volume.texture.use(0)
            _uniform(prog, "volume").value = 0
            _uniform(prog, "eye").value = tuple(eye)
            _uniform(prog, "to_body").write(model.rotation.astype("f4").tobytes())  # column-major: R^T
            _uniform(prog, "base").value = tuple(model.translation)
            _uniform(prog, "corner").value = tuple(volume.origin)
            _uniform(prog, "extent").value = tuple(volume.extent)
            _uniform(prog, "planes").write(planes.tobytes())
            _uniform(prog, "plane_count").value = kept
            _uniform(prog, "guest_planes").write(guest_planes.tobytes())
            _uniform(prog, "guest_end").write(guest_ends.tobytes())
            _uniform(prog, "guest_count").value = len(guests[:MAX_GUESTS])
            _uniform(prog, "sigma").value = self.config.volume_sigma
            _uniform(prog, "step_length").value = self.config.volume_step * volume.spacing
            _uniform(prog, "max_steps").value = VOLUME_MAX_STEPS
            _uniform(prog, "segment").value = segment
            self._bodies.draw(moderngl.TRIANGLES, first, count)

        return op

    def _side_vertices(self, model: ContainerModel, side: SideLayer, eye: np.ndarray, cos: np.ndarray) -> np.ndarray:
        """Front side faces with their DCS fragments: (3T, 6) corners as x, y, z, u, v, shade.

        The fragments come from the colour node's own `fragments` (seed eq. 3.7), so the
        buffer is spread over the faces exactly as the colour node deposits into it.
        """
        index, faces, normals = model.side_faces()
        width = side.columns * side.spacing
        length = np.pi * model.radius if model.radius else width
        _, _, table = side_fragments(faces, normals, eye, side.axis, length)
        body = model.liquid()
        assert body is not None and model.level_y is not None  # sides are drawn only for a body
        shown = index[table[:, 0].astype(int)]  # body face of each fragment, in WS order
        tris, owner = mesh.fan(body, shown)
        row_of = np.zeros(len(body.faces), int)
        row_of[shown] = np.arange(len(shown))
        rows = table[row_of[owner]]
        uv = mesh.fragment_uv(tris, rows, side.axis, model.level_y, width, side.rows * side.spacing)
        return np.hstack([tris, uv, _shade(cos[owner])[:, None]])

    def _surface_op(self, model: ContainerModel, body, layer: SurfaceLayer, plain) -> Callable[[], None]:
        cap = body.vertices[body.faces[body.cap]]
        layer.update_holes(cap, body)
        planes = np.zeros((MAX_PLANES, 3), np.float32)
        hp = mesh.half_planes(cap)[:MAX_PLANES]  # a hull with more edges is clipped less tightly
        planes[: len(hp)] = hp
        prog = self.prog["surface"]
        if layer.rippling:
            vao, first, count = self._grid(layer.shape, self.config.ripple_stride), 0, None
        else:
            tris, _ = mesh.fan(body, [body.cap])
            first, count = self._caps.add((tris[:, [0, 2]] - layer.origin[[0, 2]]) / layer.spacing)

        def op() -> None:
            self._target.depth_mask = True
            self.ctx.polygon_offset = 0.0, 0.0
            for unit, (tex, name) in enumerate(
                ((layer.colour, "colour"), (layer.mask, "mask"), (layer.heights, "heights"))
            ):
                tex.use(unit)
                _uniform(prog, name).value = unit
            _uniform(prog, "origin").value = (layer.origin[0], model.level_y, layer.origin[2])
            _uniform(prog, "spacing").value = layer.spacing
            _uniform(prog, "grid").value = (layer.shape[1], layer.shape[0])
            _uniform(prog, "ripple_origin").value = tuple(layer.ripple_origin)
            _uniform(prog, "ripple_size").value = tuple(layer.ripple_size)
            _uniform(prog, "plain").value = tuple(plain)
            _uniform(prog, "n_planes").value = len(hp)
            _uniform(prog, "planes").write(planes.tobytes())
            if count is None:
                vao.render(moderngl.TRIANGLES)
            else:
                self._caps.draw(moderngl.TRIANGLES, first, count)

        return op

    def _grid(self, shape: tuple, stride: int) -> moderngl.VertexArray:
        """Every `stride`-th node of a (ny, nx) grid (and the last), triangulated; made once.

        llvmpipe pays per triangle: a full 80 x 80 grid (12,600 triangles) costs more than the
        rest of the frame, and ripples are smooth enough to be drawn from fewer nodes.
        """
        if (shape, stride) not in self._grids:
            ji = [np.unique(np.r_[np.arange(0, n, stride), n - 1]) for n in shape]
            j, i = np.meshgrid(*ji, indexing="ij")
            nodes = self.ctx.buffer(np.stack([i, j], -1).astype("f4").tobytes())
            index = self.ctx.buffer(mesh.grid_triangles(*j.shape).astype("i4").tobytes())
            self._grids[shape, stride] = self.ctx.vertex_array(self.prog["surface"], [(nodes, "2f", "in_ij")], index)
        return self._grids[shape, stride]

    def _floor_vao(self) -> moderngl.VertexArray:
        quad = np.array([[-1, 0, -1], [1, 0, -1], [-1, 0, 1], [1, 0, 1]], "f4") * 5.0
        _uniform(self.prog["floor"], "tile").value = 0.1
        _uniform(self.prog["floor"], "light").value = (0.42, 0.42, 0.44)
        _uniform(self.prog["floor"], "dark").value = (0.3, 0.3, 0.32)
        return self.ctx.vertex_array(self.prog["floor"], [(self.ctx.buffer(quad.tobytes()), "3f", "in_pos")])

    def _draw_floor(self, aspect: float) -> None:
        # The quad lies at y = 0 in its buffer; lift it by floor_y through the matrix.
        lift = np.identity(4)
        lift[1, 3] = self.floor_y - 1e-4
        _uniform(self.prog["floor"], "mvp").write((self.camera.matrix(aspect) @ lift).T.astype("f4").tobytes())
        self._floor.render(moderngl.TRIANGLE_STRIP)

    def release(self) -> None:
        """Free every GL object the scene made (the context stays)."""
        layers: list[SurfaceLayer | SideLayer] = [*self.surfaces.values(), *self.side_layers.values()]
        for layer in layers:
            layer.release()
        for stream in (self._faces, self._sides, self._points, self._caps):
            stream.release()
        for vao in (*self._grids.values(), self._floor):
            vao.release()
        self.fbo.release()
        if self._background_fbo is not None:
            self._background_fbo.release()
