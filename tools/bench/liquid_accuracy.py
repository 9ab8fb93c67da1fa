"""Run time against error for the liquid model's numerics, each error against an exact
reference that is not the code's own (``bench liquid`` runs these):

- the level solve (safeguarded Newton at three tolerances, and bisection) over the lab cup's
  tilts and fills, against the convex-hull and pyvista volumes at the level it returns;
- particle flight over tick rates (60-480 Hz): positions against the closed-form ballistic
  path, and where a stream meets the tank's liquid against the path's own crossing of the
  level plane, with the tick's cost; at the default rate also with the ticks batched as a
  real-time node's wakes batch them (frames, timer jitter, stalls);
- ripples: the frequency of a square and a round tank's first two standing waves against the
  wave equation's (c pi m / L; c j'_m / R with j'_m the first zero of J_m'), over grid spacing
  and substeps, and the damping against the amplitude the model keeps per tick.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from liquidlab.nodes.liquid import ripples as rp
from liquidlab.nodes.liquid.level import bisect_level, level_for_volume, solve_level
from liquidlab.nodes.liquid.model import FixedStepper, LiquidModel
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import rotation_from_tilt
from liquidlab.nodes.world.scene import load_scene
from liquidlab.tools.bench import describe
from liquidlab.tools.bench.oracle import hull_volume_below

SCENES = Path(__file__).resolve().parents[2] / "launch" / "scenes"
RATES_HZ = (60.0, 120.0, 240.0, 480.0)
DEFAULT_RTOL, DEFAULT_RATE_HZ = 1e-9, 120.0  # the model's: marked on the Pareto fronts


def _pyvista_volume_below(poly: geo.Polyhedron, y: float) -> float:
    """The second oracle (m^3): VTK's clip of the closed surface at Y = y."""
    import pyvista as pv

    faces = np.concatenate([[len(f), *f] for f in poly.faces])
    mesh = pv.PolyData(poly.vertices, faces)
    return mesh.clip_closed_surface(normal=(0, -1, 0), origin=(0, y, 0), tolerance=1e-12).volume


def level_accuracy(quick: bool) -> dict:
    """Each solver's time (ms, p50 over the cases) and worst relative volume error at the level
    it returns, against the hull oracle (every case) and pyvista (every fourth)."""
    spec = load_scene(SCENES / "lab.toml").containers[1]
    cavity = geo.cavity(spec)
    tilts = (0.0, 30.0, 60.0) if quick else (0.0, 15.0, 30.0, 45.0, 60.0, 75.0)
    fills = (0.2, 0.6, 0.95) if quick else (0.05, 0.2, 0.4, 0.6, 0.8, 0.95)
    cases = []
    for tilt in tilts:
        poly = geo.transformed(cavity, rotation_from_tilt(0, np.radians(tilt), 0), np.zeros(3))
        cap = geo.capacity(poly)
        cases += [(tilt, fill, poly, fill * cap) for fill in fills]
    solvers: dict[str, Callable] = {
        "newton rtol=1e-6": functools.partial(solve_level, rtol=1e-6),
        "newton rtol=1e-9 (default)": functools.partial(solve_level, rtol=DEFAULT_RTOL),
        "newton rtol=1e-12": functools.partial(solve_level, rtol=1e-12),
        "bisection rtol=1e-9": lambda f, v, lo, hi, y0: bisect_level(f, v, lo, hi, rtol=DEFAULT_RTOL),
    }
    rows = {}
    for name, solve in solvers.items():
        ms, hull_err, vtk_err = [], [], []
        for k, (_, _, poly, v) in enumerate(cases):
            ys = poly.vertices[:, 1]
            fun = functools.partial(geo.volume_area_below, poly)
            start = level_for_volume(poly, v * 0.98).y  # a warm start, as from the last tick
            t = time.perf_counter()
            res = solve(fun, v, ys.min(), ys.max(), start)
            ms.append((time.perf_counter() - t) * 1e3)
            hull_err.append(abs(hull_volume_below(poly, res.y) - v) / v)
            if k % 4 == 0:
                vtk_err.append(abs(_pyvista_volume_below(poly, res.y) - v) / v)
        rows[name] = {**describe(ms), "hull_error_max": max(hull_err), "pyvista_error_max": max(vtk_err)}
    return {"cases": len(cases), "tilts_deg": list(tilts), "fills": list(fills), "solvers": rows}


def flight_accuracy(quick: bool) -> dict:
    """Per tick rate: the worst position error (m) of a thrown particle against the ballistic
    path over 0.5 s, the worst horizontal error (m) of where a thrown stream meets the lab
    tank's liquid against the path's crossing of the level plane, and the cost of a simulated
    second (ms) of the lab with that stream."""
    lab = load_scene(SCENES / "lab.toml")
    rows, patterns = {}, {}
    for rate in RATES_HZ:
        scene = replace(lab, world=replace(lab.world, rate_hz=rate), faucets=(), containers=lab.containers[:1])
        model = LiquidModel(scene)
        g, dt = scene.world.gravity, model.dt
        start, velocity = np.array([0.0, 0.6, -0.3]), np.array([0.0, 0.5, 0.8])  # thrown up and over
        model.add_particles(start[None], velocity)
        worst = 0.0
        for k in range(1, int(0.5 * rate) + 1):
            model.step()
            if len(model._particles.pos) != 1:
                break
            t = k * dt
            exact = start + velocity * t + np.array([0.0, -0.5 * g * t * t, 0.0])
            worst = max(worst, float(np.abs(model._particles.pos[0] - exact).max()))
        landing = _landing(scene, quick)
        landing.pop("positions")
        rows[f"{rate:g} Hz"] = {"rate_hz": rate, "path_error_max_m": worst, **landing, **_floor(scene, quick)}
        if rate == DEFAULT_RATE_HZ:
            patterns = pattern_landings(scene, quick)
    return {"rows": rows, "frame_patterns": patterns}


def _floor(scene, quick: bool) -> dict:
    """Particles thrown clear of the tank, one at a time: the worst horizontal distance (m)
    from where each path crosses the floor to where it was when the model removed it (the
    floor keeps no landing point: a particle goes, with its volume, at the first tick below)."""
    g, floor, rng = scene.world.gravity, scene.world.floor_y, np.random.default_rng(2)
    worst = 0.0
    for _ in range(5 if quick else 20):
        start = np.array([rng.uniform(0.3, 0.5), rng.uniform(0.2, 0.6), rng.uniform(-0.1, 0.1)])
        velocity = np.array([rng.uniform(0.2, 1.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)])
        model = LiquidModel(scene)
        model.add_particles(start[None], velocity[None], volume=1e-15)
        while len(model._particles.pos):
            model.step()
        t_removed = model.tick * model.dt
        t_cross = (velocity[1] + np.sqrt(velocity[1] ** 2 + 2 * g * (start[1] - floor))) / g
        worst = max(worst, float(np.linalg.norm(velocity[[0, 2]] * (t_removed - t_cross))))
    return {"floor_error_max_m": worst}


def frame_patterns(rate_hz: float) -> dict[str, np.ndarray]:
    """Wall times (s) of a real-time node's wakes over a simulated second and a bit, by name: one
    a tick, 60 Hz frames, a timer jittered by up to ±4 ms, and one stalled 50 ms every 0.25 s."""
    n, rng = int(1.2 * rate_hz), np.random.default_rng(3)
    ticks = np.arange(1, n + 1) / rate_hz
    stalls = 0.05 * np.floor(ticks / 0.25)
    return {
        "a wake a tick": ticks,
        "60 Hz frames": np.arange(1, n // 2 + 1) / 60.0,
        "timer jitter ±4 ms": np.maximum.accumulate(ticks + rng.uniform(-0.004, 0.004, n)),
        "a 50 ms stall every 0.25 s": ticks + stalls,
    }


def pattern_landings(scene, quick: bool) -> dict:
    """The stream of ``_landing`` stepped as a real-time node steps it: `FixedStepper` turning
    each pattern's wake times into ticks. Per pattern: its worst landing error (m) and how far
    (m) its landings lie from those of one wake a tick (0: the frames change nothing)."""
    runs = {name: _landing(scene, quick, wakes) for name, wakes in frame_patterns(scene.world.rate_hz).items()}
    base = runs["a wake a tick"]["positions"]
    return {
        name: {
            "landing_error_max_m": r["landing_error_max_m"],
            "ticks": r["ticks"],
            "max_difference_m": float(np.abs(r["positions"] - base).max())
            if r["positions"].shape == base.shape
            else None,
        }
        for name, r in runs.items()
    }


def _landing(scene, quick: bool, wakes: np.ndarray | None = None) -> dict:
    """Particles thrown from random points over the tank: the worst horizontal distance (m) of
    a landing from the nearest path's crossing of the level, and ms per simulated second. With
    ``wakes`` (wall times, s), the ticks are run in the batches a `FixedStepper` makes of them."""
    model = LiquidModel(scene)
    level, g = model.containers()[0].level_y, scene.world.gravity
    rng = np.random.default_rng(1)
    n = 40 if quick else 200
    starts = np.c_[rng.uniform(-0.05, 0.05, n), rng.uniform(0.35, 0.5, n), rng.uniform(-0.05, 0.05, n)]
    velocities = np.c_[rng.uniform(-0.2, 0.2, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.2, 0.2, n)]
    model.add_particles(starts, velocities, volume=1e-15)  # too little to raise the level
    landed: list = []
    ticks = int(1.0 * scene.world.rate_hz)
    stepper = FixedStepper(scene.world.rate_hz)
    stepper.due(0.0)
    batches = [1] * ticks if wakes is None else [stepper.due(w) for w in wakes]
    t = time.perf_counter()
    for batch in batches:
        for _ in range(min(batch, ticks - model.tick)):
            landed += model.step()
    ms_per_s = (time.perf_counter() - t) * 1e3
    errors = []
    for e in landed:  # each event names no particle: match it to the path nearest its landing
        crossing = []
        for p, v in zip(starts, velocities):
            tc = (v[1] + np.sqrt(v[1] ** 2 + 2 * g * (p[1] - level))) / g
            crossing.append(p[[0, 2]] + v[[0, 2]] * tc)
        errors.append(float(np.min(np.linalg.norm(np.array(crossing) - e.position[[0, 2]], axis=1))))
    return {
        "landed": len(landed),
        "landing_error_max_m": max(errors),
        "ms_per_simulated_s": ms_per_s,
        "ticks": model.tick,
        "positions": np.array([e.position for e in landed]),
    }


RIPPLE_SPACINGS_M = (0.006, 0.003, 0.0015)
RIPPLE_COURANTS = (0.7, 0.35, 0.175)  # 1, 2 and 4 substeps a tick at 3 mm
TANK_M = 0.192  # the square tank's side and the round one's diameter: 32, 64 and 128 cells
DEEP_M = 0.1  # deep enough for the model's top wave speed


def standing_wave(shape: str, mode: int, spacing: float, courant: float, decay: float, seconds: float):
    """A ``shape`` ("square" or "round") tank's standing wave ``mode`` (1 or 2) set on the
    model's grid and left to ring: its fitted angular frequency (rad/s) and amplitude kept per
    tick, the exact frequency, and the ms per simulated second."""
    from scipy.optimize import curve_fit
    from scipy.special import jnp_zeros, jv

    dt = 1 / DEFAULT_RATE_HZ
    ripples = rp.Ripples(spacing, TANK_M / 2, dt, courant=courant, decay=decay)
    sides = 4 if shape == "square" else 128
    angles = np.pi / 4 - 2 * np.pi * np.arange(sides) / sides  # ccw seen from above (+y)
    reach = TANK_M / 2 * (np.sqrt(2) if shape == "square" else 1.0)
    ring = np.c_[reach * np.cos(angles), np.zeros(sides), reach * np.sin(angles)]
    ripples.set_surface(np.zeros(3), 0.0, 0, lambda: ring)
    cells = (np.arange(ripples.n) + 0.5) * spacing
    x, z = np.meshgrid(ripples.origin[0] + cells, ripples.origin[2] + cells)  # u[j, i]: row j along z
    c = rp.MAX_SPEED  # sqrt(g h) at DEEP_M is faster: the model's cap
    if shape == "square":
        shape_u, exact = np.cos(mode * np.pi * (x + TANK_M / 2) / TANK_M), c * mode * np.pi / TANK_M
    else:
        k = float(jnp_zeros(mode, 1)[0]) / (TANK_M / 2)
        shape_u, exact = jv(mode, k * np.hypot(x, z)) * np.cos(mode * np.arctan2(z, x)), c * k
    shape_u = shape_u * ripples.mask
    ripples.u[:] = 1e-3 * shape_u / np.abs(shape_u).max()
    ripples.still = False
    weight = (shape_u * shape_u).sum()
    amplitude, start = [], time.perf_counter()
    for _ in range(int(seconds * DEFAULT_RATE_HZ)):
        ripples.step(DEEP_M, 9.81)
        amplitude.append(float((ripples.u * shape_u).sum() / weight))
    ms_per_s = (time.perf_counter() - start) * 1e3 / seconds
    t = dt * np.arange(1, len(amplitude) + 1)

    def ringing(t, a, rate, omega, phase):
        return a * np.exp(-rate * t) * np.cos(omega * t + phase)

    (a, rate, omega, phase), _ = curve_fit(ringing, t, amplitude, p0=(amplitude[0], -np.log(decay) / dt, exact, 0.0))
    return {
        "omega": abs(float(omega)),
        "exact": exact,
        "kept_per_tick": float(np.exp(-rate * dt)),
        "ms_per_s": ms_per_s,
    }


def ripple_accuracy(quick: bool) -> dict:
    """Frequency error (undamped, over spacing and substeps) and damping error (the default
    grid and decay) for both tanks and modes."""
    rows = {}
    spacings = RIPPLE_SPACINGS_M[:2] if quick else RIPPLE_SPACINGS_M
    courants = RIPPLE_COURANTS[:2] if quick else RIPPLE_COURANTS
    for shape in ("square", "round"):
        for mode in (1, 2):
            for d in spacings:
                for courant in courants:
                    w = standing_wave(shape, mode, d, courant, 1.0, 4.0 if quick else 8.0)
                    subs = max(1, int(np.ceil(rp.MAX_SPEED / DEFAULT_RATE_HZ / d / courant)))
                    rows[f"{shape} mode {mode}, {d * 1e3:g} mm, {subs} substep{'s' if subs > 1 else ''}"] = {
                        "shape": shape,
                        "mode": mode,
                        "spacing_m": d,
                        "substeps": subs,
                        "frequency_error": abs(w["omega"] - w["exact"]) / w["exact"],
                        "ms_per_simulated_s": w["ms_per_s"],
                        "default": d == 0.003 and courant == rp.COURANT,
                    }
            damped = standing_wave(shape, mode, 0.003, rp.COURANT, rp.DECAY_PER_TICK, 2.0)
            rows[f"{shape} mode {mode}, damped"] = {
                "kept_per_tick": damped["kept_per_tick"],
                "stated": rp.DECAY_PER_TICK,
            }
    return {"rows": rows}


def table(acc: dict) -> str:
    """Markdown tables of ``level_accuracy`` and ``flight_accuracy``."""
    lv, fl = acc["level"], acc["flight"]
    lines = [
        f"| level solver ({lv['cases']} tilts x fills, warm) | p50 (ms) | worst error vs hull | vs pyvista |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {k} | {r['p50']:.4f} | {r['hull_error_max']:.1e} | {r['pyvista_error_max']:.1e} |"
        for k, r in lv["solvers"].items()
    ]
    lines += [
        "",
        "| tick rate | path error (m) | landing error (m) | floor: off the crossing (m) | ms per simulated s |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {k}{' (default)' if r['rate_hz'] == DEFAULT_RATE_HZ else ''} | {r['path_error_max_m']:.1e} | "
        f"{r['landing_error_max_m']:.1e} | {r['floor_error_max_m']:.1e} | {r['ms_per_simulated_s']:.1f} |"
        for k, r in fl["rows"].items()
    ]
    lines += ["", "| frame pattern (120 Hz ticks) | landing error (m) | landings moved from one wake a tick (m) |"]
    lines += ["|---|---|---|"]
    lines += [
        f"| {k} | {r['landing_error_max_m']:.1e} | {r['max_difference_m']} |" for k, r in fl["frame_patterns"].items()
    ]
    if "ripples" in acc:
        lines += [
            "",
            "| ripples (standing wave) | frequency error | ms per simulated s | kept per tick (stated) |",
            "|---|---|---|---|",
        ]
        for k, r in acc["ripples"]["rows"].items():
            if "kept_per_tick" in r:
                lines.append(f"| {k} | | | {r['kept_per_tick']:.5f} ({r['stated']:g}) |")
            else:
                mark = " (default)" if r["default"] else ""
                lines.append(f"| {k}{mark} | {r['frequency_error']:.2%} | {r['ms_per_simulated_s']:.1f} | |")
    return "\n".join(lines)


def plot(acc: dict, out_dir: Path, guests: dict | None = None) -> list[str]:
    """Run time against error for the level solvers, the tick rates and the ripples, each with
    its Pareto front and the default marked, and for 0-4 guests in a host (`bench_guests`'s
    results: one solver, no front); returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    level = [(r["p50"], max(r["hull_error_max"], 1e-17), k) for k, r in acc["level"]["solvers"].items()]
    flight = [
        (
            r["ms_per_simulated_s"],
            r["landing_error_max_m"],
            f"{r['rate_hz']:g} Hz" + (" (default)" if r["rate_hz"] == DEFAULT_RATE_HZ else ""),
        )
        for r in acc["flight"]["rows"].values()
    ]
    waves = [
        (r["ms_per_simulated_s"], r["frequency_error"], k + (" (default)" if r["default"] else ""))
        for k, r in acc.get("ripples", {"rows": {}})["rows"].items()
        if "frequency_error" in r and r["shape"] == "round" and r["mode"] == 1
    ]
    dipping = [
        (
            r["p50"],
            max(r["level_error"], 1e-17),
            f"{r['guests']} guests" + ("" if r["level_error"] else ": 0, drawn at 1e-17"),
        )
        for r in (guests or {"rows": []})["rows"]
    ]
    names = []
    for name, points, xlabel, ylabel, title in (
        ("liquid_level_pareto.png", level, "warm solve p50 (ms)", "worst volume error vs hull oracle", "Level solve"),
        ("liquid_flight_pareto.png", flight, "ms per simulated second", "worst landing error (m)", "Particle flight"),
        (
            "liquid_ripples_pareto.png",
            waves,
            "ms per simulated second",
            "frequency error (round tank, mode 1)",
            "Ripples",
        ),
        ("liquid_guests.png", dipping, "tick p50 (ms)", "host level error vs hull oracle", "Guests in the tank"),
    ):
        if not points:
            continue
        fig, ax = plt.subplots(figsize=(6, 4))
        points = sorted(points)
        for t, e, k in points:
            ax.scatter(t, e, label=k, marker="*" if "default" in k else "o", s=120 if "default" in k else 40)
        if name != "liquid_guests.png":  # the guests are one solver's cost and error, not a choice
            front = [(t, e) for i, (t, e, _) in enumerate(points) if all(e < e2 for _, e2, _ in points[:i])]
            ax.plot(*zip(*front), "k--", lw=1, label="Pareto front")
        ax.set(xlabel=xlabel, ylabel=ylabel, yscale="log", title=f"{title}: run time against error")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(Path(out_dir) / name, dpi=100)
        plt.close(fig)
        names.append(name)
    return names
