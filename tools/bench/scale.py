"""Benchmark of how the cost grows: each dimension swept alone from the lab, the rest held.

- particles in flight (the lab scene without its faucet, N particles falling from 3-5 m, so
  none lands while timed): the liquid tick;
- containers (K octagonal cups in a row, every other one holding 150 mL and filling from a
  faucet of its own): the liquid tick, and the colour tick with a drop landing in each filled
  one;
- colour grid spacing (the colour suite's default scene, its faucet running): the colour tick;
- render resolution (the lab in the "glass" configuration, the render suite's changing frames):
  the frame time, on llvmpipe;
- subscribers per topic (one node publishing 1 KB at 500 Hz to 1-8 node receivers through the
  hub, each its own process): the one-way latency and the hub's CPU per message.

Per point the median tick (or frame) of a run, with its p25-p75; per sweep the growth
exponent, the slope of log time against log size over the upper half of the sweep (above the
fixed costs). ``run(out_dir, quick)`` writes ``scale.json`` and ``scale.png``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from liquidlab.messages import InflowEvent
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.stepper import ColourStepper
from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.world.scene import load_scene, scene_from_dict, scene_to_dict
from liquidlab.tools.bench import case, write
from liquidlab.tools.bench.colour import default_scene, faucet_tick
from liquidlab.tools.bench.graph import fan_out
from liquidlab.tools.bench.render import PARTICLES

LAB = Path(__file__).resolve().parents[2] / "launch" / "scenes" / "lab.toml"
SWEEPS = {  # name -> (sizes, quick sizes)
    "particles": ((100, 300, 1000, 3000, 10000, 20000, 50000), (100, 1000, 10000)),
    "containers": ((2, 4, 8, 16), (2, 4, 8)),
    "spacing_mm": ((6.0, 4.5, 3.0, 2.0, 1.5), (6.0, 3.0, 1.5)),
    "resolution": ((640 * 480, 1280 * 720, 1920 * 1080, 2560 * 1440, 3840 * 2160), (640 * 480, 1280 * 720)),
    "subscribers": ((1, 2, 4, 8), (1, 4)),
    "drops": ((10, 100, 1000, 3000), (10, 300)),
}
ASPECT = 16 / 9
RED = np.array([0.9, 0.1, 0.1, 1.0])
TARGETS = {"slope": 1.1, "liquid_ms_at_20000_particles": 4.0, "liquid_ms_at_8_containers": 4.0}


def _ms(steps: dict, n: int, rounds: int = 6) -> dict:
    """Median and p25-p75 (ms) of n calls of each of ``steps`` (a function per size), timed in
    interleaved rounds: the machine's drift over the sweep falls on every size alike, not on
    the last ones (which set the growth exponent)."""
    times: dict = {k: [] for k in steps}
    for r in range(rounds):
        for k, step in steps.items():
            for _ in range(n // rounds + (r < n % rounds)):
                start = time.perf_counter()
                step()
                times[k].append((time.perf_counter() - start) * 1e3)
    out = {}
    for k, t in times.items():
        p25, p50, p75 = np.percentile(t, [25, 50, 75])
        out[k] = {"p50": float(p50), "p25": float(p25), "p75": float(p75), "n": len(t)}
    return out


def _lab_without_faucets() -> dict:
    plain = scene_to_dict(load_scene(LAB))
    plain.pop("path", None)
    return plain | {"faucets": []}


def particles_in_flight(n: int, seed: int = 0) -> LiquidModel:
    """The lab without its faucet, ``n`` particles falling from 3 to 5 m over a square metre."""
    model = LiquidModel(scene_from_dict(_lab_without_faucets()))
    rng = np.random.default_rng(seed)
    model.add_particles(rng.uniform([-0.5, 3.0, -0.5], [0.5, 5.0, 0.5], (n, 3)), np.zeros((n, 3)))
    return model


def row_of_cups(k: int):
    """A scene of ``k`` octagonal cups 12 cm apart, every other one holding 150 mL and filling
    from a faucet 20 cm over it (60 mL/s)."""
    plain = _lab_without_faucets()
    faucets = [
        {"name": f"tap{i}", "position": [0.12 * i, 0.3, 0.0], "rate_ml_per_s": 60.0, "colour": [0.9, 0.1, 0.1, 1.0]}
        for i in range(0, k, 2)
    ]
    cups = [
        {
            "name": f"cup{i}",
            "shape": "prism",
            "sides": 8,
            "radius": 0.04,
            "height": 0.08,
            "thickness": 0.003,
            "base": [0.12 * i, 0.004, 0.0],
            "volume_ml": 150.0 if i % 2 == 0 else 0.0,
            "colour": [0.2, 0.4, 0.9, 1.0],
            "transparent": True,
        }
        for i in range(k)
    ]
    return scene_from_dict(plain | {"containers": cups, "faucets": faucets})


def _containers_steps(k: int) -> dict:
    """The liquid tick and the colour tick (a drop landing in each filled cup) of ``row_of_cups(k)``."""
    scene = row_of_cups(k)
    liquid = LiquidModel(scene)
    for _ in range(60):  # the streams reach their cups
        liquid.step()
    colour = ColourModel(scene)
    colour.set_view([0.0, 0.35, 0.9])
    ColourStepper(colour).step({c.name: c for c in liquid.containers()}, liquid.tick)  # placed once
    filled = [c for c in liquid.containers() if c.volume > 0]
    rng = np.random.default_rng(1)

    def colour_tick() -> None:
        for c in filled:
            landing = np.asarray(c.base) + [0.005 * rng.normal(), c.level_y - c.base[1], 0.0]
            colour.inflow(InflowEvent(container=c.name, position=landing, volume=1e-7, colour=RED))
        colour.step(1 / 120)

    for _ in range(5):
        colour_tick()
    return {"liquid": liquid.step, "colour": colour_tick}


def _render_points(cases: dict[str, tuple[int, int]], frames: int) -> dict | str:
    """Frame times of the lab ("glass") per case, name -> (pixels, particles drawn); the reason
    instead without GL."""
    from liquidlab.nodes.render import gl
    from liquidlab.nodes.render.camera import Camera
    from liquidlab.nodes.render.scene import CONFIGS, Scene
    from liquidlab.tools.bench.render import Feed

    try:
        surface = gl.create("headless")
    except gl.GLUnavailable as exc:
        return str(exc)
    spec = load_scene(LAB)
    camera = Camera(eye=np.array([0.25, 0.42, 0.65]), target=np.array([0.03, 0.14, 0.0]))
    out = {}
    try:
        for key, (size, particles) in cases.items():
            height = int(round((size / ASPECT) ** 0.5))
            scene = Scene(surface.ctx, int(round(height * ASPECT)), height, CONFIGS["glass"], camera)
            scene.update_scene(spec)
            feed, k = Feed(scene, spec, np.random.default_rng(1), particles=particles), iter(range(10**9))

            def frame(scene=scene, feed=feed, k=k) -> None:
                feed.apply(scene, next(k))
                scene.render()
                scene.ctx.finish()

            for _ in range(3):
                frame()
            out[key] = _ms({key: frame}, frames, rounds=1)[key]  # one scene at a time
            scene.release()
    finally:
        surface.close()
    return out


def _inflow_steps(counts) -> dict:
    """The colour tick of the default scene with ``n`` drops landing in the tank every tick (the
    particles that reach it), per count."""
    steps = {}
    for n in counts:
        model, rng = default_scene(), np.random.default_rng(1)
        for _ in range(5):
            faucet_tick(model, rng, int(n), 0.01)
        steps[str(n)] = lambda model=model, rng=rng, n=int(n): faucet_tick(model, rng, n, 0.01)
    return steps


def slope(sizes, ms) -> float:
    """The growth exponent: the least-squares slope of log ms against log size over the upper
    half of the sweep (at least its last two points)."""
    x, y = np.log(np.asarray(sizes, dtype=float)), np.log(np.asarray(ms, dtype=float))
    upper = slice(min(len(x) // 2, len(x) - 2), None)
    return float(np.polyfit(x[upper], y[upper], 1)[0])


def _sweep(sizes, points: dict) -> dict:
    ms = [points[str(s)]["p50"] for s in sizes]
    return {"sizes": list(sizes), "points": points, "slope": slope(sizes, ms)}


def run(out_dir: Path, quick: bool = False) -> dict:
    """Run every sweep; write scale.json and scale.png into ``out_dir``."""
    n = 20 if quick else 60
    pick: dict[str, tuple] = {name: sizes[1] if quick else sizes[0] for name, sizes in SWEEPS.items()}
    res: dict = {"suite": "scale", "quick": quick, "targets": TARGETS, "sweeps": {}}
    # one model at a time, as the node runs one: with big models interleaved, the allocator's
    # state (glibc's mmap threshold, raised by the largest model's freed arrays) changes what
    # the others' temporaries cost by up to x4
    parts = {
        str(s): case(f"{s} particles in flight", _ms, {s: particles_in_flight(int(s)).step}, n, rounds=1)[s]
        for s in pick["particles"]
    }
    res["sweeps"]["liquid tick / particles in flight"] = _sweep(pick["particles"], parts)
    cups = {str(k): _containers_steps(int(k)) for k in pick["containers"]}
    for part in ("liquid", "colour"):
        points = case(f"{part} tick / containers", _ms, {k: v[part] for k, v in cups.items()}, n)
        res["sweeps"][f"{part} tick / containers"] = _sweep(pick["containers"], points)
    steps = {}
    for d in pick["spacing_mm"]:
        model, rng = default_scene(spacing=d / 1000), np.random.default_rng(1)
        for _ in range(10):
            faucet_tick(model, rng)
        steps[str(d)] = lambda model=model, rng=rng: faucet_tick(model, rng)
    grids = case("colour tick / grid spacing", _ms, steps, n)
    cells = [round((1 / d) ** 2, 6) for d in pick["spacing_mm"]]  # cells grow as 1 / d^2
    res["sweeps"]["colour tick / grid cells (1/d^2, d in mm)"] = _sweep(
        cells, {str(c): grids[str(d)] for c, d in zip(cells, pick["spacing_mm"], strict=True)}
    )
    inflows = case("colour tick / drops landing", _ms, _inflow_steps(pick["drops"]), n)
    res["sweeps"]["colour tick / drops landing a tick"] = _sweep(pick["drops"], inflows)
    frame_cases = {f"{s} px": (s, PARTICLES) for s in pick["resolution"]}
    frame_cases |= {f"{k} particles": (1280 * 720, k) for k in pick["particles"]}
    frames = case("frame time / resolution, particles", _render_points, frame_cases, 10 if quick else 30)
    if isinstance(frames, str):
        res["render_skipped"] = frames
    else:
        for what, sizes in (("pixels", pick["resolution"]), ("particles drawn at 1280x720", pick["particles"])):
            unit = "px" if what == "pixels" else "particles"
            res["sweeps"][f"frame time / {what}"] = _sweep(sizes, {str(s): frames[f"{s} {unit}"] for s in sizes})
    fans = {
        str(k): case(f"{k} subscribers", fan_out, int(k), 500 if quick else 2000, 0.002) for k in pick["subscribers"]
    }
    res["sweeps"]["hub hop latency / subscribers"] = _sweep(pick["subscribers"], fans)
    cpu = {k: {q: v["hub_cpu_ms_per_message"] for q in ("p25", "p50", "p75")} for k, v in fans.items()}
    res["sweeps"]["hub CPU per message / subscribers"] = _sweep(pick["subscribers"], cpu)
    write(out_dir, "scale", res)
    plot(res, Path(out_dir) / "scale.png")
    return res


def plot(res: dict, path: Path) -> None:
    """Log-log lines per sweep, each with its slope."""
    from matplotlib.figure import Figure

    sweeps = res["sweeps"]
    fig = Figure(figsize=(4 * len(sweeps), 3.4), layout="constrained")
    for ax, (name, sweep) in zip(fig.subplots(1, len(sweeps), squeeze=False)[0], sweeps.items(), strict=True):
        p = [sweep["points"][str(s)] for s in sweep["sizes"]]
        ms = np.array([q["p50"] for q in p])
        err = np.array([[q["p50"] - q["p25"] for q in p], [q["p75"] - q["p50"] for q in p]])
        ax.errorbar(sweep["sizes"], ms, yerr=err, marker="o")
        ax.set(xscale="log", yscale="log", title=f"{name}\nslope {sweep['slope']:.2f}", ylabel="ms (median)")
    fig.savefig(path, dpi=90)


def table(res: dict) -> str:
    """One row per sweep: the median at each size, and the growth exponent."""
    lines = ["| sweep | size: median ms (p25–p75) | growth exponent (upper half) |", "|---|---|---|"]
    for name, sweep in res["sweeps"].items():
        cells = ", ".join(
            f"{s:g}: {sweep['points'][str(s)]['p50']:.2f} ({sweep['points'][str(s)]['p25']:.2f}–"
            f"{sweep['points'][str(s)]['p75']:.2f})"
            for s in sweep["sizes"]
        )
        lines.append(f"| {name} | {cells} | {sweep['slope']:.2f} |")
    if "render_skipped" in res:
        lines.append(f"| frame time / pixels | skipped: {res['render_skipped']} | |")
    return "\n".join(lines)


def misses(res: dict) -> list[str]:
    """The targets missed: growth above TARGETS["slope"] in particles or containers (the liquid
    tick), the liquid tick over its bound at 20,000 particles or 8 containers."""
    out = []
    for name, at, bound in (
        ("liquid tick / particles in flight", "20000", TARGETS["liquid_ms_at_20000_particles"]),
        ("liquid tick / containers", "8", TARGETS["liquid_ms_at_8_containers"]),
    ):
        sweep = res["sweeps"][name]
        if sweep["slope"] > TARGETS["slope"]:
            out.append(f"{name}: growth exponent {sweep['slope']:.2f} > {TARGETS['slope']}")
        if at in sweep["points"] and (ms := sweep["points"][at]["p50"]) > bound:
            out.append(f"{name}: {ms:.2f} ms at {at} > {bound} ms")
    return out
