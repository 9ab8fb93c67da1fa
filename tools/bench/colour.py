"""Benchmark of the colour model: tick cost, the flat tick, and run time against error.

``run(out_dir, quick)`` writes ``colour.json`` and ``colour_pareto.png`` into ``out_dir`` and
returns the results; ``table(results)`` renders them as Markdown. Run it with
``liquidlab bench colour``.

- tick: one colour tick of the default scene as the issue states it (surface grids 0.24 m
  and 0.16 m across, d = 3 mm, 3 layers, both DCS buffers, the faucet's 10 particles per
  tick landing in the larger one, the smaller one diffusing a drop), float32 and float64,
  against the seed's one-step scheme in the same run;
- moving cup: the lab's scripted demo (``nodes/script/scripts/demo.toml``: fill under the tap,
  carry, pour into the tank, dip, lift) through the liquid model, fed to a real colour node as
  the running lab feeds it (its ``/liquid/containers`` and ``/liquid/inflow`` callbacks, the
  renderer subscribed, so the surface and side images are built and encoded every other tick,
  at 60 Hz of 120); the node's own tick, CPU (thread time) and wall;
- flat tick: the same scene at rest (no inflow, every field flat): no diffusion work;
- Pareto: per method, D' and resolution, the median time of one tick (5 fields x 3 layers,
  float32) against the max error after 1 s (120 ticks) of a sharp-edged field against the
  exact solution (the DCT on a rectangle, ``expm_multiply`` on a disk); the Pareto front of
  each D' and the default's place on it.
- volume: the moving-cup demo with ``[colour] sides = "volume"`` (the tank's and the cup's
  voxel fields, their messages built at 60 Hz) at the lab's 3 mm and at 6 mm; and per method
  and voxel size, one tick of a plume in the cup's body against its colour error after 1 s
  (``expm_multiply`` on the voxels' Laplacian, the same tick of the lab's D = 1e-4 m^2/s).
"""

from __future__ import annotations

import functools
import math
import time
import uuid
from dataclasses import replace
from pathlib import Path

import numpy as np

from liquidlab.messages import InflowEvent
from liquidlab.nodes.colour.diffusion import Diffuser, choose_method
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.reference import exact
from liquidlab.nodes.colour.side import face_normals
from liquidlab.nodes.colour.volume import VolumeField
from liquidlab.nodes.world.geometry import cavity
from liquidlab.nodes.world.scene import load_scene, scene_from_dict
from liquidlab.tools.bench import Pacer, case, describe, pareto, timed, write

SCENES = Path(__file__).resolve().parents[2] / "launch" / "scenes"
SCRIPTS = Path(__file__).resolve().parents[2] / "nodes" / "script" / "scripts"
EYE = (0.0, 0.35, 0.9)  # the moving-cup bench's viewer (the stress lab's), so side buffers run

TARGETS_MS = {"tick_p50": 2.0, "flat_tick_p50": 0.05, "moving_cpu_p50": 2.0, "volume_cpu_p50": 2.0}
VOXELS_M = (0.003, 0.006)  # the lab's grid spacing, and twice it
TICK = 1 / 120
RADII = {"tank": 0.12, "cup": 0.08}
CENTRES = {"tank": np.array([0.0, 0.1, 0.0]), "cup": np.array([0.3, 0.1, 0.0])}
LEVEL_Y = 0.1


def _scene(spacing: float = 0.003):
    return scene_from_dict(
        {
            "colour": {"grid_spacing": spacing, "layers": 3, "diffusion": 1.0e-4, "sides": True},
            "containers": [
                {"name": "tank", "shape": "prism", "sides": 8, "radius": 0.1, "height": 0.13, "volume_ml": 2000.0},
                {"name": "cup", "shape": "prism", "sides": 8, "radius": 0.066, "height": 0.09, "volume_ml": 500.0},
            ],
        }
    )


def _octagon(centre, radius, y):
    a = 2 * np.pi * np.arange(8) / 8
    return np.stack([centre[0] + radius * np.cos(a), np.full(8, y), centre[2] + radius * np.sin(a)], 1)


def _body(section, bottom_y):
    low = section * [1, 0, 1] + [0, bottom_y, 0]
    k = len(section)
    faces = [np.array([low[i], low[(i + 1) % k], section[(i + 1) % k], section[i]])[::-1] for i in range(k)] + [low]
    return faces, face_normals(faces)


def default_scene(dtype=np.float32, method="auto", side_method="auto", spacing: float = 0.003) -> ColourModel:
    """The issue's default scene (grid spacing ``spacing`` m), placed, viewed, with a drop in the cup."""
    model = ColourModel(_scene(spacing), method=method, side_method=side_method, dtype=dtype)
    model.set_view([0.15, 0.45, -0.9])
    for name in RADII:
        _place(model, name)
    model.inflow(
        InflowEvent(
            container="cup",
            position=(CENTRES["cup"] + [0.02, 0, 0]).tolist(),
            volume=2e-5,
            colour=np.asarray([0.1, 0.2, 0.9, 1.0]),
            source="pour",
        )
    )
    return model


_GEOMETRY = {name: (_octagon(CENTRES[name], 0.92 * r, LEVEL_Y),) for name, r in RADII.items()}
_GEOMETRY = {name: (s, *_body(s, LEVEL_Y - 0.08)) for name, (s,) in _GEOMETRY.items()}


def _place(model, name):
    """What the node does each tick: the section, level, C, r and the liquid body's faces."""
    section, faces, normals = _GEOMETRY[name]
    model.update_container(name, section, LEVEL_Y, CENTRES[name], RADII[name])
    model.set_side_faces(name, faces, normals)


def faucet_tick(model, rng, drops: int = 10, spread: float = 0.002) -> int:
    """One tick of the default scene: the faucet's ``drops`` drops into the tank (scattered by
    ``spread`` m), geometry, diffusion; the substeps done."""
    for _ in range(drops):
        p = CENTRES["tank"] + [0.03 + spread * rng.normal(), 0, spread * rng.normal()]
        model.inflow(
            InflowEvent(
                container="tank", position=p, volume=1e-7, colour=np.array([0.9, 0.1, 0.1, 1.0]), source="faucet"
            )
        )
    for name in RADII:
        _place(model, name)
    return model.step(TICK)


def bench_tick(quick: bool) -> dict:
    """Ticks of the three variants interleaved (one of each in turn), so that the load of
    a shared machine falls on all alike and the ratios to the seed's scheme hold."""
    n = 150 if quick else 600
    variants: dict[str, dict] = {
        "float32": {},
        "float64": {"dtype": np.float64},
        "seed one-step (float32)": {"method": "seed", "side_method": "seed"},
    }
    models = {k: default_scene(**kw) for k, kw in variants.items()}
    rngs = {k: np.random.default_rng(1) for k in variants}
    for k, model in models.items():
        for _ in range(20):
            faucet_tick(model, rngs[k])
    ms: dict[str, list[float]] = {k: [] for k in variants}
    work: dict[str, list[int]] = {k: [] for k in variants}
    for _ in range(n):
        for k, model in models.items():
            t = time.perf_counter()
            work[k].append(faucet_tick(model, rngs[k]))
            ms[k].append((time.perf_counter() - t) * 1e3)
    out = {k: describe(ms[k]) | {"substeps_per_tick": float(np.mean(work[k]))} for k in variants}
    base = out["seed one-step (float32)"]["p50"]
    for row in out.values():
        row["ratio_to_seed"] = row["p50"] / base
    return out


def demo_frames(quick: bool, scene_path: Path = SCENES / "lab.toml", seconds: float | None = None, **colour):
    """The scene and, per tick, the inflow events and container states of the lab's demo
    (the liquid model's work, done before timing) in the lab scene or another of its shape;
    ``quick``: its first 16 s (fill, carry, pour, start of the dip); ``seconds``: its first
    that many; ``colour``: fields of its ``[colour]`` replaced."""
    from liquidlab.messages import ContainerStates
    from liquidlab.nodes.liquid.model import LiquidModel
    from liquidlab.nodes.script.keyframes import load_script

    scene = load_scene(scene_path)
    scene = replace(scene, colour=replace(scene.colour, **colour))
    script = load_script(SCRIPTS / "demo.toml")
    liquid = LiquidModel(scene)
    seconds = seconds if seconds is not None else 16.0 if quick else script.duration
    ticks = int(seconds * scene.world.rate_hz)
    frames = []
    for i in range(ticks):
        liquid.set_pose(script.target, *script.at(i / scene.world.rate_hz))
        events = liquid.step()
        states = ContainerStates(containers=liquid.containers(), tick=liquid.tick)
        frames.append((events, states))
    return scene, frames


def bench_moving(quick: bool, warm: int = 120, paced: bool = False, **colour) -> dict:
    """The colour node's tick in the lab's scripted demo: p50/p99 of its CPU (thread time)
    and wall ms over the demo's ticks after the first ``warm``; ``paced``: in real time,
    sleeping between ticks as the node does (see bench.Pacer); ``colour``: fields of the
    scene's ``[colour]`` replaced."""
    from liquidlab.messages import Scene
    from liquidlab.nodes.colour.node import ColourNode
    from liquidlab.nodes.world.scene import scene_to_dict

    scene, frames = demo_frames(quick, **colour)
    cpu, wall = np.empty(len(frames)), np.empty(len(frames))
    node = ColourNode(name="bench_colour", graph_name=f"bench-colour-{uuid.uuid4().hex[:8]}", auto_hub=False)
    try:
        node.on_scene(Scene(**scene_to_dict(scene)))
        assert node.model is not None and node.stepper is not None  # the scene is in use
        node.model.set_view(np.array(EYE))
        node.link._subscribed = (["/colour/"], set())  # as the hub's registry says with a renderer
        pacer = Pacer(scene.world.rate_hz) if paced else None
        for i, (events, states) in enumerate(frames):
            if pacer:
                pacer.wait()
            node.stepper.add_inflow(states.tick, events)
            # The heavy topics at 60 Hz of the 120 Hz ticks, as in real time (the bench
            # runs faster than that, which would otherwise publish them less often).
            node._next_heavy = 0.0 if i % 2 == 0 else math.inf
            t, c = time.perf_counter(), time.thread_time()
            node.on_containers(states)
            cpu[i], wall[i] = time.thread_time() - c, time.perf_counter() - t
    finally:
        node.close()
    return {"cpu": describe(1e3 * cpu[warm:]), "wall": describe(1e3 * wall[warm:]), "ticks": len(frames)}


def bench_volume(quick: bool) -> dict:
    """The demo's colour tick with volume side colour per voxel size, and one tick of each
    method and voxel size against its colour error after 1 s (see the module docstring)."""
    moving = {f"{1000 * h:g} mm": bench_moving(quick, sides="volume", volume_spacing=h) for h in VOXELS_M}
    rows = []
    spec = load_scene(SCENES / "lab.toml")
    cup = next(c for c in spec.containers if c.name == "cup")
    for h in VOXELS_M:
        dprime = spec.colour.diffusion * TICK / h**2
        for method in ("ftcs", "lod"):
            field = VolumeField(cavity(cup), h, method=method)
            field.set_mask(field.mask_for(np.identity(3), np.zeros(3), 0.6 * cup.height))
            field.fill(1000.0, [0.75, 0.85, 1.0, 1.0])
            top = np.array([[0.0, 0.6 * cup.height, 0.0]])
            field.deposit_many(top, np.array([100.0]), np.array([[0.9, 0.1, 0.1, 1.0]]))
            start = field.u.copy()
            ms = []
            for _ in range(120):
                field.resting = False  # the stepper's cost, not the rest test's
                t = time.perf_counter()
                field.step(dprime)
                ms.append(1e3 * (time.perf_counter() - t))
            want = exact(start, field.mask, 120 * dprime)
            wet = field.mask
            error = np.abs(field.carried()[wet] - (want[1:, wet] / want[0, wet]).T).max()
            rows.append(dict(voxel_m=h, dprime=dprime, method=method, ms=float(np.median(ms)), error=float(error)))
    return {"moving": moving, "methods": rows}


def bench_flat(quick: bool) -> dict:
    model = ColourModel(_scene())
    model.set_view([0.15, 0.45, -0.9])
    for name in RADII:
        _place(model, name)
    work = []
    n = 500 if quick else 3000
    ms = timed(lambda: work.append(model.step(TICK)), n)[0]

    def with_geometry():
        for name in RADII:
            _place(model, name)
        work.append(model.step(TICK))

    geometry = describe(timed(with_geometry, n)[0])
    return describe(ms) | {"substeps": int(sum(work)), "with_geometry": geometry}


def _sharp(mask, layers=3):
    u = np.zeros((1, layers) + mask.shape)
    n = mask.shape[0]
    c = n // 2
    u[:, 0, c - n // 8 : c + n // 16, c - n // 5 : c] = 1.0
    u[:, 0, c + n // 8, c + n // 6] = 1.0
    u[:, 1:, c - 1 : c + 1, :] = 0.6
    return u * mask


def _domain(kind: str, n: int) -> np.ndarray:
    if kind == "rect":
        return np.ones((n, n), dtype=bool)
    yy, xx = np.mgrid[0:n, 0:n]
    return (xx - (n - 1) / 2) ** 2 + (yy - (n - 1) / 2) ** 2 <= (0.48 * n) ** 2


def bench_pareto(quick: bool) -> list:
    dprimes = [0.1, 1.0, 10.0] if quick else [0.1, 0.5, 1.0, 2.0, 5.0, 10.0]
    sizes = [32] if quick else [40, 80]
    ticks = 120
    rows = []
    for n in sizes:
        for kind in ("disk", "rect"):
            mask = _domain(kind, n)
            u0 = _sharp(mask)
            methods = ["ftcs", "lod", "seed"] + (["dct"] if kind == "rect" else [])
            for dprime in dprimes:
                ref = exact(u0, mask, ticks * dprime)
                group = []
                for method in methods:
                    d = Diffuser(mask, 1, 3, np.float64)
                    u = u0.copy()
                    with np.errstate(all="ignore"):
                        for _ in range(ticks):
                            d.step(u, dprime, method)
                        error = float(np.nan_to_num(np.abs(u - ref).max(), nan=np.inf))
                    fields = np.repeat(u0, 5, axis=0).astype(np.float32)
                    d32 = Diffuser(mask, 5, 3, np.float32)
                    with np.errstate(all="ignore"):
                        ms = timed(functools.partial(d32.step, fields, dprime, method), 5 if quick else 15)[0]
                    group.append(
                        dict(
                            n=n,
                            domain=kind,
                            dprime=dprime,
                            method=method,
                            ms=float(np.median(ms)),
                            error=error,
                            default=method == choose_method(dprime, kind == "rect"),
                        )
                    )
                # The front among the gamut-safe methods: the seed's scheme is shown for
                # comparison (it is FTCS when D' <= 1/6 and blows up past 0.18).
                safe = [g for g in group if g["method"] != "seed"]
                front = pareto([(g["ms"], g["error"]) for g in safe])
                for g in group:
                    g["pareto"] = g in safe and safe.index(g) in front
                rows += group
    return rows


def plot(rows: list, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(r["n"] for r in rows)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    colours = {"ftcs": "tab:blue", "lod": "tab:green", "dct": "tab:purple", "seed": "tab:red"}
    for ax, kind in zip(axes, ("disk", "rect")):
        sel = [r for r in rows if r["n"] == n and r["domain"] == kind]
        for dprime in sorted({r["dprime"] for r in sel}):
            group = [r for r in sel if r["dprime"] == dprime]
            front = sorted((r for r in group if r["pareto"]), key=lambda r: r["ms"])
            ax.plot([r["ms"] for r in front], [max(r["error"], 1e-16) for r in front], "k-", lw=0.8, alpha=0.5)
            for r in group:
                e = min(max(r["error"], 1e-16), 1e3)
                ax.scatter(
                    r["ms"],
                    e,
                    c=colours[r["method"]],
                    s=70 if r["default"] else 25,
                    marker="*" if r["default"] else "o",
                    edgecolors="k" if r["pareto"] else "none",
                    zorder=3 if r["default"] else 2,
                )
                ax.annotate(f"{dprime:g}", (r["ms"], e), fontsize=7, xytext=(3, 2), textcoords="offset points")
        ax.axhline(1 / 255, color="gray", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{kind} {n}x{n}x3 (labels: D'; star: default; ring: Pareto)")
        ax.set_xlabel("ms per tick (5 fields, float32)")
    axes[0].set_ylabel("max error after 1 s (1e3 = blown up)")
    for m, c in colours.items():
        axes[1].scatter([], [], c=c, label=m)
    axes[1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir: Path, quick: bool = False) -> dict:
    """Run every part; write colour.json and colour_pareto.png; return the results."""
    res: dict = {
        "targets_ms": TARGETS_MS,
        "tick": case("tick", bench_tick, quick),
        "moving": case("moving cup", bench_moving, quick),
        "moving_paced": case("moving cup in real time", bench_moving, quick, paced=True),
        "flat_tick": case("flat field tick", bench_flat, quick),
        "pareto": case("error against the exact solution", bench_pareto, quick),
        "volume": case("volume colour", bench_volume, quick),
        "quick": quick,
    }
    write(out_dir, "colour", res)
    plot(res["pareto"], Path(out_dir) / "colour_pareto.png")
    return res


def misses(results: dict) -> list[str]:
    """The targets missed (``TARGETS_MS``), each said with its figure."""
    targets = results["targets_ms"]
    figures = {
        "tick_p50": ("default tick p50", results["tick"]["float32"]["p50"]),
        "flat_tick_p50": ("flat tick p50", results["flat_tick"]["p50"]),
        "moving_cpu_p50": ("moving cup tick CPU p50", results["moving"]["cpu"]["p50"]),
        "volume_cpu_p50": ("volume tick CPU p50 at 3 mm", results["volume"]["moving"]["3 mm"]["cpu"]["p50"]),
    }
    return [f"{label} {ms:.3f} ms > {targets[key]:g} ms" for key, (label, ms) in figures.items() if ms > targets[key]]


def table(results: dict) -> str:
    """The results as Markdown tables."""

    def row(label: str, r: dict, digits: int = 3, substeps: str = "", ratio: str = "") -> str:
        return f"| {label} | {r['p50']:.{digits}f} | {r['p99']:.{digits}f} | {substeps} | {ratio} |"

    moving, paced, flat = results["moving"], results["moving_paced"], results["flat_tick"]
    lines = [
        "| colour tick (default scene) | p50 ms | p99 ms | substeps/tick | ÷ seed |",
        "|---|---|---|---|---|",
        *(
            row(label, r, substeps=f"{r['substeps_per_tick']:.1f}", ratio=f"{r['ratio_to_seed']:.2f}")
            for label, r in results["tick"].items()
        ),
        row("moving cup (the lab's scripted demo), node tick CPU", moving["cpu"]),
        row("moving cup (the lab's scripted demo), node tick wall", moving["wall"]),
        row("moving cup in real time, sleeping between ticks as the node does, CPU", paced["cpu"]),
        row("moving cup in real time, sleeping between ticks as the node does, wall", paced["wall"]),
        row("flat scene (at rest): step", flat, 4, f"{flat['substeps']} in {2 * flat['n']} ticks"),
        row("flat scene: geometry updates + step", flat["with_geometry"], 4),
        *(
            row(f"volume side colour, {h} voxels: node tick CPU", r["cpu"])
            for h, r in results["volume"]["moving"].items()
        ),
        "",
        "| voxel | D' | method | ms/tick (the cup's body) | max colour error 1 s |",
        "|---|---|---|---|---|",
        *(
            f"| {1000 * r['voxel_m']:g} mm | {r['dprime']:.3g} | {r['method']} | {r['ms']:.3f} | {r['error']:.2e} |"
            for r in results["volume"]["methods"]
        ),
        "",
        "| n | domain | D' | method | ms/tick | max error 1 s | Pareto | default |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results["pareto"]:
        error = "blown up" if not math.isfinite(r["error"]) or r["error"] > 1e3 else f"{r['error']:.2e}"
        lines.append(
            f"| {r['n']} | {r['domain']} | {r['dprime']:g} | {r['method']} | {r['ms']:.3f} | "
            f"{error} | {'yes' if r['pareto'] else ''} | {'yes' if r['default'] else ''} |"
        )
    return "\n".join(lines)
