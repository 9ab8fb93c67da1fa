"""Benchmark of the liquid model: tick cost, the level solvers, guests, and run time against
error (``liquid_accuracy``).

``run(out_dir, quick)`` writes ``liquid.json`` and the Pareto plots ``liquid_level_pareto.png``,
``liquid_flight_pareto.png`` and ``liquid_ripples_pareto.png`` into ``out_dir`` and returns the
results; ``table(results)`` renders them as Markdown. Run it with ``liquidlab bench liquid``.
"""

from __future__ import annotations

import functools
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from liquidlab.nodes.liquid.level import bisect_level, extrapolated_start, level_for_volume, solve_level
from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.script.keyframes import load_script
from liquidlab.nodes.script.node import DEMO, ScriptNode
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt
from liquidlab.nodes.world.scene import ContainerSpec, SceneSpec, load_scene
from liquidlab.tools.bench import Pacer, case, describe, timed, write
from liquidlab.tools.bench import liquid_accuracy as accuracy
from liquidlab.tools.bench.oracle import host_level

SCENES = Path(__file__).resolve().parents[2] / "launch" / "scenes"
# Wall-time targets (ms, at most): a lab tick p50 (busy and moving cup) and p99 (busy), an idle
# scene's tick p50, a warm level solve's p50 as the model does it, and what each guest in a host
# adds to the tick p50 (the fitted slope).
TARGETS_MS = {"tick_p50": 1.0, "tick_p99": 3.0, "warm_level": 0.3, "idle_tick": 0.1, "per_guest": 0.1}
# Where guest tubes stand in the lab tank (x, z m), the tap pouring between them.
GUEST_PLACES = ((0.065, 0.0), (-0.065, 0.0), (0.0, 0.065), (0.0, -0.065))


def guest_scene(k: int) -> SceneSpec:
    """The lab tank (3 L) with k fixed tubes standing in it and the tap over its middle."""
    lab = load_scene(SCENES / "lab.toml")
    tank = replace(lab.containers[0], volume_ml=3000.0)
    tube = ContainerSpec("tube", shape="frustum", radius=0.02, top_radius=0.022, height=0.16, thickness=0.002)
    tubes = [replace(tube, name=f"tube{i}", base=(x, 0.02, z)) for i, (x, z) in enumerate(GUEST_PLACES[:k])]
    return replace(lab, containers=(tank, *tubes), faucets=(replace(lab.faucets[0], position=(0.0, 0.55, 0.0)),))


def bench_guests(quick: bool) -> dict:
    """Tick cost with 0-4 guests in one host, the tap raising its level every tick, timed in
    interleaved rounds (so the machine's drift falls on every count alike); and the host's
    level against the convex-hull oracle at the end."""
    models = [LiquidModel(guest_scene(k)) for k in range(len(GUEST_PLACES) + 1)]
    for m in models:
        for _ in range(100):  # the stream reaches the tank
            m.step()
    runs: list[list] = [[] for _ in models]
    for _ in range(10 if quick else 40):
        for m, times in zip(models, runs):
            times.append(timed(m.step, 20))
    rows = []
    for k, (m, times) in enumerate(zip(models, runs)):
        wall, cpu = np.concatenate(times, axis=1)
        tank, *tubes = m._list
        solids = [geo.transformed(t.outer_b, t.R, t.t) for t in tubes]
        y = host_level(tank.volume, tank.cavity(), solids)
        rows.append(_stats((wall, cpu)) | {"guests": k, "level_error": abs(tank.level_y - y) / y})
    per_guest = float(np.polyfit([r["guests"] for r in rows], [r["p50"] for r in rows], 1)[0])
    return {"rows": rows, "per_guest_ms": per_guest}


def _stats(times: tuple[np.ndarray, np.ndarray]) -> dict:
    """p50 and p99 of the wall times and of the CPU times (ms), and their count."""
    wall, cpu = times
    return describe(wall) | {f"cpu_{k}": v for k, v in describe(cpu).items() if k != "n"}


def busy_lab() -> LiquidModel:
    """The lab with the tap running into the cup, which is tilted and pours into the tank."""
    model = LiquidModel(load_scene(SCENES / "lab.toml"))
    q = matrix_to_quat(rotation_from_tilt(0.0, np.radians(35), 0.0))
    model.set_pose("cup", [0.22, 0.30, 0.0], q)
    for _ in range(500):  # until the cup is full and pouring: steady state
        model.step()
    return model


def _baseline() -> None:
    """A fixed workload of 100 small numpy operations: the machine's speed in the same run."""
    a = np.arange(1000.0)
    for _ in range(100):
        a = a * 1.0000001


def script_rate_hz() -> float:
    """The script node's pose rate (Hz): its ``rate`` parameter's default, as the lab runs it."""
    return next(p.default for p in ScriptNode.parameters if p.name == "rate")


def moving_cup(pose_hz: float, quick: bool = False, paced: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU times (ms) of every tick of the lab's scripted demo, driven as the lab does.

    The script node publishes the cup's pose at ``pose_hz`` from script time 0; the liquid
    node applies each one before its next tick (120 Hz), so with poses at 60 Hz every other
    tick starts at a new pose. The whole 26 s path: filling under the tap, carrying, tilting
    and pouring, dipping and lifting out (quick: its first 40%, filling and carrying).
    ``paced``: in real time, sleeping between ticks as the node does (see bench.Pacer).
    """
    script = load_script(DEMO)
    model = LiquidModel(load_scene(SCENES / "lab.toml"))
    rate = model.scene.world.rate_hz
    ticks = int(script.duration * rate) + 1
    ticks = ticks * 2 // 5 if quick else ticks
    per_tick = pose_hz / rate
    times = []
    pacer = Pacer(rate) if paced else None
    for i in range(ticks):
        # as in the node: the pose is applied on arrival, outside the tick's timing
        if i == 0 or int(i * per_tick) > int((i - 1) * per_tick):  # a pose came since the last
            model.set_pose(script.target, *script.at(i / rate))
        if pacer:
            pacer.wait()
        times.append(timed(model.step, 1))
    wall, cpu = np.concatenate(times, axis=1)
    return wall, cpu


def bench_ticks(quick: bool) -> dict:
    n = 400 if quick else 3000
    base = _stats(timed(_baseline, n))
    busy = busy_lab()
    busy_ms = timed(busy.step, n)
    idle = LiquidModel(load_scene(SCENES / "prism.toml"))
    idle.step()
    idle_ms = timed(idle.step, n)
    return {
        "busy": {
            **_stats(busy_ms),
            "particles": busy.stats["particles"],
            "ripple_substeps": busy.stats["ripple_substeps"],
        },
        "moving_cup": {
            **_stats(moving_cup(script_rate_hz(), quick)),
            "pose_hz": script_rate_hz(),
            "path": "first 40% of the path" if quick else "the whole path",
        },
        "moving_cup_paced": _stats(moving_cup(script_rate_hz(), quick, paced=True)),
        "idle": _stats(idle_ms),
        "idle_over_busy": float(np.median(idle_ms[0]) / np.median(busy_ms[0])),
        "baseline_100_numpy_ops": base,
        "busy_over_baseline": float(np.median(busy_ms[1]) / base["cpu_p50"]),
    }


def bench_level(quick: bool) -> dict:
    """Warm solves through a tilt sweep of the lab cup; Newton against bisection.

    Newton starts as the model does in a smooth move: from the line through the last two levels.
    """
    spec = load_scene(SCENES / "lab.toml").containers[1]
    cav = geo.cavity(spec)
    target = 0.4 * geo.capacity(cav)
    tilts = np.arange(0.0, 60.0, 0.5 if quick else 0.1)
    polys = [geo.transformed(cav, rotation_from_tilt(0, np.radians(t), 0), np.zeros(3)) for t in tilts]
    rows = {}
    for name, tol in (("newton", 1e-9), ("newton", 1e-12), ("bisection", 1e-9), ("bisection", 1e-12)):
        levels: list[float] = []
        ms, steps, resid = [], [], []  # (timed with the wall clock only)
        for poly in polys:
            ys = poly.vertices[:, 1]
            fun = functools.partial(geo.volume_area_below, poly)
            t = time.perf_counter()
            if name == "newton":
                y0 = extrapolated_start(*levels[-2:]) if len(levels) > 1 else (levels[-1] if levels else None)
                res = solve_level(fun, target, ys.min(), ys.max(), y0, rtol=tol)
            else:
                res = bisect_level(fun, target, ys.min(), ys.max(), rtol=tol)
            ms.append((time.perf_counter() - t) * 1e3)
            steps.append(res.steps)
            resid.append(res.residual / target)
            levels.append(res.y)
        rows[f"{name} rtol={tol:g}"] = {
            **describe(ms[1:]),
            "steps_median": float(np.median(steps[1:])),
            "steps_max": int(max(steps[1:])),
            "residual_max": float(max(resid)),
        }
    base = rows["bisection rtol=1e-09"]["p50"]
    for r in rows.values():
        r["speedup_vs_bisection"] = base / r["p50"]
    return {
        "solvers": rows,
        "model_warm_solve": _stats(timed(_model_warm_solve(), 200 if quick else 1000)),
    }


def _model_warm_solve():
    """A call doing one warm level solve, as the model does it (value and slope start)."""
    spec = load_scene(SCENES / "lab.toml").containers[1]
    poly = geo.transformed(geo.cavity(spec), rotation_from_tilt(0, 0.3, 0), np.zeros(3))
    state = {"res": level_for_volume(poly, 2e-4), "v": 2e-4}

    def solve():
        state["v"] += 1e-7  # one particle more, as when the tap runs
        state["res"] = level_for_volume(poly, state["v"], state["res"])

    return solve


def run(out_dir: Path, quick: bool = False) -> dict:
    """Run the suite; write liquid.json and the plots into ``out_dir``."""
    acc = {
        "level": case("level against the hull's exact volume", accuracy.level_accuracy, quick),
        "flight": case("flight against the exact parabola", accuracy.flight_accuracy, quick),
        "ripples": case("ripples against standing waves", accuracy.ripple_accuracy, quick),
    }
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    res: dict = {
        "suite": "liquid",
        "quick": quick,
        "targets_ms": TARGETS_MS,
        "ticks": case("ticks", bench_ticks, quick),
        "level": case("level solvers", bench_level, quick),
        "guests": case("guests in a host", bench_guests, quick),
        "accuracy": acc,
    }
    res["plots"] = accuracy.plot(acc, Path(out_dir), res["guests"])
    write(out_dir, "liquid", res)
    return res


def misses(results: dict) -> list[str]:
    """The targets missed (``TARGETS_MS``), each said with its figure (wall time)."""
    t, targets = results["ticks"], results["targets_ms"]
    figures = (  # (what, its figure in ms, the target's key)
        ("busy lab tick p50", t["busy"]["p50"], "tick_p50"),
        ("busy lab tick p99", t["busy"]["p99"], "tick_p99"),
        ("moving cup tick p50", t["moving_cup"]["p50"], "tick_p50"),
        ("moving cup tick in real time p50", t["moving_cup_paced"]["p50"], "tick_p50"),
        ("idle scene tick p50", t["idle"]["p50"], "idle_tick"),
        ("warm level solve p50", results["level"]["model_warm_solve"]["p50"], "warm_level"),
        ("cost of a guest in a host (slope)", results["guests"]["per_guest_ms"], "per_guest"),
    )
    return [f"{what} {ms:.3f} ms > {targets[key]:g} ms" for what, ms, key in figures if ms > targets[key]]


def table(results: dict) -> str:
    """The results as Markdown tables."""
    t, lv = results["ticks"], results["level"]

    def row(label, r, target=""):
        return f"| {label} | {r['p50']:.4f} | {r['p99']:.4f} | {r['cpu_p50']:.4f} | {r['cpu_p99']:.4f} | {target} |"

    lines = [
        "| measurement | wall p50 (ms) | wall p99 (ms) | CPU p50 (ms) | CPU p99 (ms) | target (ms) |",
        "|---|---|---|---|---|---|",
        row(
            f"busy lab tick (tap, cup pouring, ripples; {t['busy']['particles']} particles)",
            t["busy"],
            "p50 <= 1, p99 <= 3",
        ),
        row(
            f"moving cup (the lab's scripted demo, a pose at {t['moving_cup']['pose_hz']:g} Hz, "
            f"{t['moving_cup']['path']})",
            t["moving_cup"],
            "p50 <= 1",
        ),
        row("moving cup in real time, sleeping between ticks as the node does", t["moving_cup_paced"], "p50 <= 1"),
        row("idle scene tick", t["idle"], "<= 0.1"),
        row("warm level solve (model, one more particle)", lv["model_warm_solve"], "<= 0.3"),
        row("baseline: 100 small numpy operations (machine speed)", t["baseline_100_numpy_ops"]),
        "",
        "| level solver (tilt sweep, warm) | p50 (ms) | steps median / max | worst residual | speed-up vs bisection |",
        "|---|---|---|---|---|",
    ]
    for k, v in lv["solvers"].items():
        lines.append(
            f"| {k} | {v['p50']:.3f} | {v['steps_median']:.0f} / {v['steps_max']} | "
            f"{v['residual_max']:.1e} | {v['speedup_vs_bisection']:.1f}x |"
        )
    lines += [
        "",
        "| guests in the tank (tap running) | tick p50 (ms) | p99 (ms) | level error vs oracle (relative) |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {r['guests']} | {r['p50']:.4f} | {r['p99']:.4f} | {r['level_error']:.1e} |"
        for r in results["guests"]["rows"]
    ]
    lines.append(f"| each guest adds (fitted slope) | {results['guests']['per_guest_ms']:.4f} | | target <= 0.1 |")
    if "accuracy" in results:
        lines += ["", accuracy.table(results["accuracy"])]
    return "\n".join(lines)
