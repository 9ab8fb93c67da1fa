"""Renderer frame rate for the lab scene in the seed's three configurations (table 4.1) and
with volume side colour (DESIGN 4.3).

Headless EGL at 640x480 and 1280x720. Every frame carries what a live frame carries: the held
cup at a new pose (swayed 2 mm and turned, as in the hand), new particles (1500 in flight), new
surface colours for the tank (80x80) and the cup (55x55), new DCS buffers (125x125 RGBA) or, for
"volume", new volume fields (the tank's 80x67x80 voxels, the cup's 31x35x31, both at the lab's
3 mm) ray-marched, then `render()` and `ctx.finish()`, so the time is the real cost. The
configurations are interleaved within each run; ratios are against "wire" in the same run.
"""

from __future__ import annotations

import os
import pathlib
import time

import msgspec
import numpy as np

from liquidlab import launch
from liquidlab.messages import ContainerState
from liquidlab.nodes.colour.side import ws_axis
from liquidlab.nodes.colour.volume import VolumeField, colour_bytes
from liquidlab.nodes.liquid.level import level_for_volume
from liquidlab.nodes.render import gl, mesh
from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.render.scene import CONFIGS, Scene
from liquidlab.nodes.render.stats import FrameStats
from liquidlab.nodes.world import geometry
from liquidlab.nodes.world.scene import load_scene
from liquidlab.tools.bench import case, write

SCENE = pathlib.Path(launch.__file__).with_name("scenes") / "lab.toml"
RESOLUTIONS = ((640, 480), (1280, 720))
SEED_TABLE_4_1 = {"wire": 160, "glass": 135, "full": 65, "volume": None}  # fps with the mouse, seed 4.1
CONFIGURATIONS = {**CONFIGS, "volume": CONFIGS["full"]}  # "full" fed volume fields instead of DCS buffers
PARTICLES = 1500
SWAY_M = 0.002  # m: how far the held cup moves about its place, a new pose every frame
VOLUME_TARGET_FPS = 60  # volume side colour at 1280x720
GRID = {"tank": 80, "cup": 55}


def _blob(colour, n: int, width: float, top: bool = False) -> np.ndarray:
    """A red dye spreading in the liquid's colour: (n, n, 4) float32, from the middle or the top."""
    j, i = np.mgrid[0:n, 0:n]
    r2 = (i - n / 2) ** 2 + (j - (0 if top else n / 2)) ** 2
    w = np.exp(-r2 / (2 * width**2))[..., None]
    return ((1 - w) * np.float32(colour) + w * np.array([0.9, 0.1, 0.1, 1.0], np.float32)).astype(np.float32)


class Feed:
    """Changing message data for every frame, prepared once so the bench times the renderer."""

    def __init__(
        self, scene: Scene, spec, rng: np.random.Generator, volumes: bool = False, particles: int = PARTICLES
    ) -> None:
        self.states, self.surfaces, self.volumes = [], {}, {}
        self.held = next(c.name for c in spec.containers if c.role == "held")
        d = spec.colour.grid_spacing
        for c, volume in zip(spec.containers, (5e-3, 3e-4)):
            cavity = scene.containers[c.name].world()[0]
            level = level_for_volume(cavity, volume).y
            zero = np.zeros(3)
            self.states.append(
                ContainerState(
                    name=c.name,
                    base=np.array(c.base, dtype=float),
                    centre=zero,
                    orientation=np.array([1.0, 0, 0, 0]),
                    tilt=zero,
                    volume=volume,
                    level=0.0,
                    level_y=level,
                    max_volume=0.0,
                    outflow_point=zero,
                )
            )
            n = GRID[c.name]
            centre = cavity.vertices.mean(axis=0)
            origin = np.array([centre[0] - (n - 1) * d / 2, level, centre[2] - (n - 1) * d / 2])
            j, i = np.mgrid[0:n, 0:n]
            xz = np.stack([origin[0] + i * d, origin[2] + j * d], -1)
            mask = mesh.inside(mesh.half_planes(geometry.section(cavity, level)), xz)
            frames = [_blob(c.colour, n, 6.0 + 2 * k) for k in range(4)]
            radius = scene.containers[c.name].radius
            assert radius is not None  # from_spec gives every container its radius
            n_side = int(np.ceil(np.pi * radius / d))  # pi r / d, as colour makes it
            sides = [_blob(c.colour, n_side, 8.0 + 3 * k, top=True) for k in range(4)]
            self.surfaces[c.name] = (origin, d, mask, frames, sides)
            if volumes:
                base = np.array(c.base, dtype=float)
                self.volumes[c.name] = _volumes(geometry.cavity(c), d, base, level, c.colour)
        # Particles land in the tank, so its surface ripples (the costly, displaced mesh).
        n = GRID["tank"]
        j, i = np.mgrid[0:n, 0:n]
        self.ripples = [0.002 * np.sin(np.hypot(i - n / 2, j - n / 2) / 3.0 - k) for k in range(4)]
        tap = np.array(spec.faucets[0].position)
        self.drops = tap + rng.normal(0, 0.004, (particles, 3)) * [1, 0, 1]
        self.speed = rng.uniform(0.0, 0.3, particles)
        self.colours = np.tile(np.float32(spec.faucets[0].colour), (particles, 1))

    def apply(self, scene: Scene, k: int) -> None:
        scene.update_containers([self._swayed(state, k) for state in self.states])
        falling = self.drops.copy()
        falling[:, 1] -= (self.speed + 0.01 * k) % 0.35  # a stream from the tap to the tank
        scene.update_particles(falling.astype(np.float32), self.colours)
        for name, (origin, d, mask, frames, sides) in self.surfaces.items():
            scene.update_surface(name, frames[k % 4], mask, origin, d)
            if name in self.volumes:
                corner, voxels, fields = self.volumes[name]
                scene.update_volume(name, fields[k % 4], voxels, corner, d)
                continue
            scene.update_side(
                name, ws_axis(origin, scene.camera.eye), 0.0, len(sides[0]) * d, origin[1], d, sides[k % 4]
            )
        origin, d = self.surfaces["tank"][:2]
        scene.update_ripples("tank", self.ripples[k % 4], origin, d)

    def _swayed(self, state: ContainerState, k: int) -> ContainerState:
        """The held container (the cup) swayed by ``SWAY_M`` and turned a little about its
        axis, another pose each frame as in the hand; the others as they stand."""
        if state.name != self.held:
            return state
        angle = 0.05 * k
        turn = np.array([np.cos(angle / 20), 0.0, np.sin(angle / 20), 0.0])  # about +y, w first
        base = state.base + SWAY_M * np.array([np.cos(angle), 0.0, np.sin(angle)])
        return msgspec.structs.replace(state, base=base, orientation=turn)


def _volumes(cavity, spacing: float, base: np.ndarray, level: float, colour) -> tuple:
    """(corner, mask, four rgba fields) of a container's liquid body with a red plume sinking
    from the middle of its surface, cropped to the liquid as the colour node sends it."""
    field = VolumeField(cavity, spacing)
    field.set_mask(field.mask_for(np.identity(3), base, level))
    box = field.box()
    x, y, z = (a[s] for a, s in zip(field.axes, box[::-1]))
    top = level - base[1]
    fields = []
    for k in range(4):
        r2 = x[None, None, :] ** 2 + (y[None, :, None] - top + 0.01 * (k + 1)) ** 2 + z[:, None, None] ** 2
        w = np.exp(-r2 / (2 * (0.01 + 0.004 * k) ** 2))[..., None]
        red = np.array([0.9, 0.1, 0.1, 1.0])
        fields.append(colour_bytes((1 - w) * np.asarray(colour) + w * red) * field.mask[box][..., None])
    corner = field.origin + spacing * np.array([box[2].start, box[1].start, box[0].start])
    return corner, field.mask[box], fields


def _measure(scene: Scene, feed: Feed, frames: int) -> dict:
    stats = FrameStats(window=frames)
    for k in range(frames):
        start = time.perf_counter()
        feed.apply(scene, k)
        scene.render()
        scene.ctx.finish()
        stats.add(start, time.perf_counter())
    return stats.summary() | {"frames": frames}


def _resolution(surface, spec, camera: Camera, size: tuple[int, int], runs: int, frames: int) -> dict:
    """Every configuration at one size, interleaved over `runs` runs of `frames` frames."""
    scenes = {name: Scene(surface.ctx, *size, cfg, camera) for name, cfg in CONFIGURATIONS.items()}
    feeds = {}
    for name, scene in scenes.items():
        scene.update_scene(spec)
        feeds[name] = Feed(scene, spec, np.random.default_rng(1), volumes=name == "volume")
        _measure(scene, feeds[name], 5)  # warm-up: shader compile, first uploads
    per_run: dict[str, list[dict]] = {name: [] for name in scenes}
    for _ in range(runs):
        for name, scene in scenes.items():
            per_run[name].append(_measure(scene, feeds[name], frames))
    for scene in scenes.values():
        scene.release()
    return _summarise(per_run)


def run(out_dir: pathlib.Path, quick: bool = False) -> dict:
    """Measure; write render.json and render.png into `out_dir`; return the results."""
    runs, frames = (3, 40) if quick else (7, 150)
    surface = gl.create("headless")
    spec = load_scene(SCENE)
    results = {
        "suite": "render",
        "quick": quick,
        "runs": runs,
        "frames_per_run": frames,
        "renderer": surface.ctx.info["GL_RENDERER"],
        "load_average": os.getloadavg(),
        "particles": PARTICLES,
        "grids": GRID,
        "side_buffer": "pi r / d square (tank 164, cup 70)",
        "seed_table_4_1_fps": SEED_TABLE_4_1,
        "resolutions": {},
    }
    camera = Camera(eye=np.array([0.25, 0.42, 0.65]), target=np.array([0.03, 0.14, 0.0]))
    for width, height in RESOLUTIONS:
        size = f"{width}x{height}"
        results["resolutions"][size] = case(size, _resolution, surface, spec, camera, (width, height), runs, frames)
    surface.close()
    results["load_average_end"] = os.getloadavg()  # the machine is shared: note how busy it was
    write(out_dir, "render", results)
    _plot(results, pathlib.Path(out_dir) / "render.png")
    return results


def _summarise(per_run: dict[str, list[dict]]) -> dict:
    """Per configuration, the median over runs of its fps (with min and max), frame times and
    fps as a ratio to "wire" in the same run."""
    out = {}
    for name, rows in per_run.items():
        fps = np.array([r["fps"] for r in rows])
        p99 = [r["frame_ms_p99"] for r in rows]
        out[name] = {
            "fps": float(np.median(fps)),
            "fps_min": float(fps.min()),
            "fps_max": float(fps.max()),
            "frame_ms_p50": float(np.median([r["frame_ms_p50"] for r in rows])),
            "frame_ms_p99": float(np.median(p99)),
            "frame_ms_p99_max": float(max(p99)),
            "ratio_vs_wire": float(np.median(fps / [r["fps"] for r in per_run["wire"]])),
        }
    return out


def misses(results: dict) -> list[str]:
    """The targets missed, each said with its figure: volume side colour at 60 fps at 1280x720."""
    fps = results["resolutions"].get("1280x720", {}).get("volume", {}).get("fps")
    return (
        [] if fps is None or fps >= VOLUME_TARGET_FPS else [f"volume at 1280x720: {fps:.0f} fps < {VOLUME_TARGET_FPS}"]
    )


def table(results: dict) -> str:
    """The results as a Markdown table, one row per resolution and configuration."""
    lines = [
        "| resolution | config | fps median (min–max) | ×wire (same run) | frame ms p50 | "
        "frame ms p99 (worst run) | seed table 4.1 fps |",
        "|---|---|---|---|---|---|---|",
    ]
    for res, rows in results["resolutions"].items():
        for name, r in rows.items():
            lines.append(
                f"| {res} | {name} | {r['fps']:.0f} ({r['fps_min']:.0f}–{r['fps_max']:.0f}) | "
                f"×{r['ratio_vs_wire']:.2f} | {r['frame_ms_p50']:.2f} | {r['frame_ms_p99']:.2f} "
                f"({r['frame_ms_p99_max']:.2f}) | {results['seed_table_4_1_fps'][name] or '–'} |"
            )
    return "\n".join(lines)


def _plot(results: dict, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    names = list(SEED_TABLE_4_1)
    seed = [SEED_TABLE_4_1[n] or 0 for n in names]
    width = 0.8 / (len(results["resolutions"]) + 1)
    for k, (res, rows) in enumerate(results["resolutions"].items()):
        fps = [rows[n]["fps"] for n in names]
        err = [
            [rows[n]["fps"] - rows[n]["fps_min"] for n in names],
            [rows[n]["fps_max"] - rows[n]["fps"] for n in names],
        ]
        ax.bar(np.arange(len(names)) + k * width, fps, width, yerr=err, capsize=3, label=f"llvmpipe {res}")
    ax.bar(
        np.arange(len(names)) + len(results["resolutions"]) * width,
        seed,
        width,
        label="seed table 4.1 (2009)",
        color="0.6",
    )
    ax.axhline(60, color="k", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(names)) + width, names)
    ax.set_ylabel("frames per second")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
