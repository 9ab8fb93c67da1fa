"""What the lab's video shows is what the model holds, frame by frame, over the whole demo.

The README's first command, headless (smaller frames), records every light topic; what it
prints and its stills are checked too. For every
other frame of the video (at 60 fps the one between differs by a sixtieth of a second; drawing
each reference frame is most of the test's time), `/render/frame` says which simulation tick it shows; at that tick each
container holding liquid must show it at the projection of its liquid body's centre: the
pixel differs from the same frame drawn with that container empty, and its hue is one of the
liquid's colours (a mix of the colours the container started with and was poured, as
published on `/scene` and `/liquid/inflow`). An empty container must show no liquid there.

The oracles share nothing with the renderer's geometry: the body's centre comes from a convex
hull of the cavity's points below the level, the projection from the `/render/view` message,
the rotation from scipy.
"""

from __future__ import annotations

import colorsys

import imageio.v3 as iio
import numpy as np
import pytest
from msgspec.structs import replace
from PIL import Image, ImageDraw
from scipy.ndimage import binary_dilation
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from liquidlab.nodes.world import geometry
from liquidlab.nodes.world.scene import scene_from_message
from liquidlab.tools.recording import Recording

pytestmark = [pytest.mark.timeout(600), pytest.mark.gl]

W, H = 480, 270
HOLDS_M3 = 5e-6  # a container above 5 mL must show its liquid
SHOWN = 18  # a liquid shown changes some channel of its patch by more than this (of 255)
NOT_SHOWN = 15  # ... an empty container changes none by more than this
HUE_DEG = 30  # the pixel's hue lies this close to the hue of some mix of its colours
STRAY = 60  # a pixel off the empty-glass frame by more than this is liquid drawn ...
MARGIN_PX = 3  # ... and not within this of a liquid body's or a particle's projection
FRAME_STRIDE = 2  # every other frame is checked
LIGHT_TOPICS_ONLY = "/colour/surface/*,/colour/side/*"


def run_lab(headless_lab, tmp_path):
    """The README's first command, headless, recorded; returns (video frames, recording path)
    once its output and stills are what a user is told and shown."""
    video, mcap = tmp_path / "lab.mp4", tmp_path / "lab.mcap"
    result = headless_lab(
        f"width:={W}",
        f"height:={H}",
        f"out:={video}",
        f"stills:={tmp_path / 'still_%02d.png'}",
        f"record:={mcap}",
        f"record_exclude:={LIGHT_TOPICS_ONLY}",
        timeout=540,
    )
    assert "[render]" in result.stdout and "simulated" in result.stdout  # live progress
    assert "%|" not in result.stdout  # no bar where no terminal shows it
    assert "wrote" in result.stdout and "lab.mp4" in result.stdout  # where the files are
    stills = sorted(tmp_path.glob("still_*.png"))
    assert len(stills) == 28 // 5 + 1, stills  # at 0, 5, ... 25 s of the demo
    last = iio.imread(stills[-1])[..., :3].astype(int)
    red = (last[..., 0] > 150) & (last[..., 1] < 90) & (last[..., 2] < 90)
    assert red.sum() > 20  # the faucet's red liquid: the stream and what catches it
    return np.stack(list(iio.imiter(video))), mcap


def read_run(mcap):
    """The recording's scene and view, and per tick: container states, particles in flight
    (positions, colours), the highest ripple per container (m) and inflow (container, colour);
    the tick each frame shows."""
    states, particles, waves, poured, shown, tick, latched = {}, {}, {}, {}, {}, 0, {}
    with Recording(mcap) as rec:
        for r in rec.messages(
            [
                "/scene",
                "/render/view",
                "/liquid/containers",
                "/liquid/particles",
                "/liquid/ripples/*",
                "/render/frame",
                "/liquid/inflow",
            ]
        ):
            m = r.decode()
            if r.topic == "/liquid/containers":
                tick = m.tick
                states[tick] = {c.name: c for c in m.containers}
            elif r.topic == "/liquid/particles":  # published after its tick's states
                particles[tick] = (m.positions, m.colours)
            elif r.topic.startswith("/liquid/ripples/"):
                waves.setdefault(tick, {})[r.topic.rsplit("/", 1)[1]] = float(np.abs(m.heights).max())
            elif r.topic == "/liquid/inflow":
                poured.setdefault(m.tick, []).extend((e.container, np.asarray(e.colour[:3])) for e in m.events)
            elif r.topic == "/render/frame":
                shown[m.frame] = m.containers_tick
            else:
                latched[r.topic] = m
    scene = scene_from_message(latched["/scene"].to_plain())
    return scene, latched["/render/view"], states, particles, waves, poured, shown


def project(view, points):
    """Pixel (x, y) of world points (N, 3) seen through a `/render/view` (an OpenGL camera)."""
    f = np.asarray(view.target) - view.eye
    f /= np.linalg.norm(f)
    s = np.cross(f, view.up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    rel = np.asarray(points) - view.eye
    x, y, depth = rel @ s, rel @ u, rel @ f
    t = 1.0 / np.tan(np.radians(view.fov_deg) / 2)
    ndc_x, ndc_y = x * t / (view.width / view.height) / depth, y * t / depth
    return np.stack([(ndc_x + 1) / 2 * view.width, (1 - ndc_y) / 2 * view.height], 1)


def world_cavity(spec, state):
    """The cavity's vertices (V, 3) and edges in the world, posed by the state."""
    body = geometry.cavity(spec)
    q = np.asarray(state.orientation)
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    return body.vertices @ R.T + np.asarray(state.base), body.edges


def liquid_points(vertices, edges, level_y):
    """The corners (N, 3) of the convex cavity below the level: its vertices below and its
    edges' crossings of the level plane."""
    pts = [vertices[vertices[:, 1] <= level_y]]
    for i, j in edges:
        a, b = vertices[i], vertices[j]
        if (a[1] - level_y) * (b[1] - level_y) < 0:
            pts.append((a + (level_y - a[1]) / (b[1] - a[1]) * (b - a))[None])
    return np.concatenate(pts)


def liquid_centre(points):
    """Centre of mass (3,) of the convex hull of the points, cut into tetrahedra about an inner point."""
    hull = ConvexHull(points)
    inner = hull.points[hull.vertices].mean(0)
    tri = hull.points[hull.simplices]
    vol = np.abs(np.einsum("ij,ij->i", tri[:, 0] - inner, np.cross(tri[:, 1] - inner, tri[:, 2] - inner)))
    return ((tri.sum(1) + inner) / 4 * vol[:, None]).sum(0) / vol.sum()


def hue_deg(rgb):
    return 360.0 * colorsys.rgb_to_hsv(*np.clip(rgb, 0, 1))[0]


def mix_hues(colours):
    """Hues (deg) of the colours (K, 3) and of mixes of each pair, sampled along the line between."""
    out = [hue_deg(c) for c in colours]
    for a in range(len(colours)):
        for b in range(a + 1, len(colours)):
            out += [hue_deg(colours[a] * (1 - w) + colours[b] * w) for w in np.linspace(0, 1, 11)]
    return np.array(out)


class Colours:
    """Per container, the distinct colours it has held or been given (to 1/50), and their mixes' hues."""

    def __init__(self, scene):
        self.known = {c.name: {tuple(np.round(np.asarray(c.colour[:3]) * 50))} for c in scene.containers}
        self._hues: dict[str, np.ndarray] = {}

    def add(self, name, rgb):
        key = tuple(np.round(rgb * 50))
        if key not in self.known[name]:
            self.known[name].add(key)
            self._hues.pop(name, None)

    def hues(self, name):
        if name not in self._hues:
            self._hues[name] = mix_hues(np.array(sorted(self.known[name])) / 50)
        return self._hues[name]


def patch(image, xy, r=2):
    """The median colour (3,) of a (2r+1)^2 patch around pixel xy."""
    x, y = np.round(xy).astype(int)
    return np.median(image[max(y - r, 0) : y + r + 1, max(x - r, 0) : x + r + 1, :3].reshape(-1, 3), 0)


class Reference:
    """The frames drawn in process with every container empty: glass, faucets and particles."""

    def __init__(self, ctx, scene, view):
        from liquidlab.nodes.render.camera import Camera
        from liquidlab.nodes.render.scene import Scene, config

        camera = Camera(eye=view.eye, target=view.target, up=view.up, fov_deg=view.fov_deg)
        self.drawn = Scene(ctx, W, H, config("full"), camera)
        self.drawn.update_scene(scene)

    def empty(self, states, particles):
        """The frame (H, W, 3) of these states and particles, every container emptied."""
        self.drawn.update_containers([replace(s, volume=0.0) for s in states.values()])
        self.drawn.update_particles(*particles)
        self.drawn.render()
        return self.drawn.read()[..., :3].astype(float)


def inside(polygon, xy):
    """Whether pixel xy lies in the convex hull of pixels (K, 2)."""
    hull = ConvexHull(polygon)
    return bool((hull.equations[:, :2] @ xy + hull.equations[:, 2] <= 0).all())


def stray_pixels(image, empty, outlines, particles, view):
    """Pixels (count) where the frame differs from the empty-glass frame away from every liquid
    body's outline (projected corners, (K, 2) each) and every particle: liquid drawn where the
    model holds none."""
    canvas = Image.new("1", (W, H))
    draw = ImageDraw.Draw(canvas)
    for outline in outlines:
        draw.polygon([tuple(p) for p in outline[ConvexHull(outline).vertices]], fill=1)
    allowed = np.array(canvas, bool)
    xy = np.floor(project(view, particles)).astype(int) if len(particles) else np.zeros((0, 2), int)
    xy = xy[(xy[:, 0] >= 0) & (xy[:, 0] < W) & (xy[:, 1] >= 0) & (xy[:, 1] < H)]
    allowed[xy[:, 1], xy[:, 0]] = True
    allowed = binary_dilation(allowed, iterations=MARGIN_PX)
    return int(((np.abs(image - empty).max(2) > STRAY) & ~allowed).sum())


def check_frames(video, scene, view, states, particles, waves, poured, shown, ctx):
    """Every ``FRAME_STRIDE``-th frame's failures, as text, and how many checks were made."""
    reference = Reference(ctx, scene, view)
    specs = {c.name: c for c in scene.containers}
    colours = Colours(scene)
    failures, checks, tick, given = [], 0, 0, 0
    nothing = (np.zeros((0, 3), np.float32), np.zeros((0, 4), np.float32))
    for i, frame in enumerate(video):
        tick = shown.get(i + 1, tick)  # an unchanged frame shows the last tick drawn
        if i % FRAME_STRIDE:
            continue
        image = frame.astype(float)
        for k in range(given, tick + 1):
            for name, rgb in poured.get(k, ()):
                colours.add(name, rgb)
        given = tick + 1
        at, flying = states[tick], particles.get(tick, nothing)
        empty = reference.empty(at, flying)
        bodies, outlines = {}, []  # container -> (centre, projected corners); every liquid's outline
        for name, state in at.items():
            vertices, edges = world_cavity(specs[name], state)
            corners = liquid_points(vertices, edges, state.level_y) if state.volume > 0 else None
            if corners is not None:  # its surface may rise and fall by its highest wave
                wave = np.array([0.0, waves.get(tick, {}).get(name, 0.0), 0.0])
                outlines.append(project(view, np.concatenate([corners - wave, corners + wave])))
            held = state.volume > HOLDS_M3
            bodies[name] = (liquid_centre(corners) if held else vertices.mean(0), outlines[-1] if held else None)
        stray = stray_pixels(image, empty, outlines, flying[0], view)
        if stray:
            failures.append(f"frame {i} (tick {tick}): liquid drawn in {stray} pixels where there is none")
        for name, state in at.items():
            if state.dipped_in is not None:  # inside another's liquid: not seen on its own
                continue
            centre, outline = bodies[name]
            xy = project(view, centre[None])[0]
            over = [o for o, (_, line) in bodies.items() if o != name and line is not None and inside(line, xy)]
            seen, glass = patch(image, xy), patch(empty, xy)
            change = np.abs(seen - glass).max()
            where = f"frame {i} (tick {tick}) {name} {state.volume * 1e6:.0f} mL at {xy.round()}"
            if outline is None:
                if not over:  # not behind or before another's liquid
                    checks += 1
                    if change > NOT_SHOWN:
                        failures.append(f"{where}: empty, yet {seen} against the glass {glass}")
                continue
            checks += 1
            if change <= SHOWN:
                failures.append(f"{where}: liquid not shown ({seen} against the glass {glass})")
                continue
            hues = np.concatenate([colours.hues(n) for n in [name, *over]])
            off = np.abs((hue_deg(seen / 255) - hues + 180) % 360 - 180).min()
            if off > HUE_DEG:
                failures.append(f"{where}: hue {hue_deg(seen / 255):.0f} is {off:.0f} deg from its colours'")
    return failures, checks


def test_every_frame_shows_the_liquid_the_model_holds(tmp_path, graph, headless_lab):
    from liquidlab.nodes.render import gl

    video, mcap = run_lab(headless_lab, tmp_path)
    scene, view, states, particles, waves, poured, shown = read_run(mcap)
    assert len(video) == 28 * 60, "the demo's 28 s at 60 fps, whatever the machine's speed"
    assert shown.get(1) == 0 and all(shown[f] == 2 * (f - 1) for f in shown), "frame k shows tick 2k"
    surface = gl.create("headless")
    try:
        failures, checks = check_frames(video, scene, view, states, particles, waves, poured, shown, surface.ctx)
    finally:
        surface.close()
    assert checks > 1.8 * len(video) / FRAME_STRIDE, "nearly every frame checked checks both containers"
    held = sum(
        s["cup"].volume > HOLDS_M3 for s in (states[shown.get(i + 1, 0)] for i in range(len(video))) if "cup" in s
    )
    assert held > 500, "the demo fills the cup"
    assert not failures, f"{len(failures)} failures, the first: " + "\n".join(failures[:12])
