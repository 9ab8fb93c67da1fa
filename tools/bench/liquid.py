"""Benchmark of the liquid model: tick cost, level solvers, particle integration under jitter.

``run(out_dir, quick)`` writes ``liquid.json`` and plots (PNG) into ``out_dir`` and returns the
results; ``table(results)`` renders them as Markdown. Run it with ``liquidlab bench liquid``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from liquidlab.nodes.liquid.level import bisect_level, extrapolated_start, level_for_volume, solve_level
from liquidlab.nodes.liquid.model import FixedStepper, LiquidModel
from liquidlab.nodes.script.keyframes import load_script
from liquidlab.nodes.script.node import DEMO, ScriptNode
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt
from liquidlab.nodes.world.scene import load_scene
from liquidlab.tools.bench import Pacer

SCENES = Path(__file__).resolve().parents[2] / "launch" / "scenes"
TARGETS_MS = {"tick_p50": 1.0, "tick_p99": 3.0, "warm_level": 0.3, "idle_tick": 0.1}


def _timed(fn, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall times and process CPU times (ms) of n calls.

    On a shared machine the wall time includes waiting for a core; the CPU time does not, so
    both are reported.
    """
    wall, cpu = np.empty(n), np.empty(n)
    for i in range(n):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall[i] = (time.perf_counter() - t) * 1e3
        cpu[i] = (time.process_time() - c) * 1e3
    return wall, cpu


def _stats(times: tuple[np.ndarray, np.ndarray]) -> dict:
    wall, cpu = times
    return {
        "p50": float(np.median(wall)),
        "p99": float(np.percentile(wall, 99)),
        "iqr": float(np.subtract(*np.percentile(wall, [75, 25]))),
        "cpu_p50": float(np.median(cpu)),
        "cpu_p99": float(np.percentile(cpu, 99)),
        "n": int(len(wall)),
    }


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


def _own_cost(n: int, runs: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Per busy tick, the least CPU time (ms) over ``runs`` identical runs of n ticks.

    The busy lab is seeded, so tick k does the same work in every run; the minimum over runs
    drops what other load on a shared machine added (preemption, a busy sibling core), and
    what is left is the tick's own cost, its rare expensive ticks included.
    """
    cpu = np.min([_timed(busy_lab().step, n)[1] for _ in range(runs)], axis=0)
    return cpu, cpu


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
    wall, cpu = np.empty(ticks), np.empty(ticks)
    pacer = Pacer(rate) if paced else None
    for i in range(ticks):
        # as in the node: the pose is applied on arrival, outside the tick's timing
        if i == 0 or int(i * per_tick) > int((i - 1) * per_tick):  # a pose came since the last
            model.set_pose(script.target, *script.at(i / rate))
        if pacer:
            pacer.wait()
        wall[i : i + 1], cpu[i : i + 1] = _timed(model.step, 1)
    return wall, cpu


def bench_ticks(quick: bool) -> dict:
    n = 400 if quick else 3000
    base = _stats(_timed(_baseline, n))
    busy = busy_lab()
    busy_ms = _timed(busy.step, n)
    idle = LiquidModel(load_scene(SCENES / "prism.toml"))
    idle.step()
    idle_ms = _timed(idle.step, n)
    return {
        "busy": {
            **_stats(busy_ms),
            "particles": busy.stats["particles"],
            "ripple_substeps": busy.stats["ripple_substeps"],
        },
        "busy_own_cost": _stats(_own_cost(n // 3)),
        "moving_cup": {
            **_stats(moving_cup(script_rate_hz(), quick)),
            "pose_hz": script_rate_hz(),
            "path": "first 40% of the path" if quick else "the whole path",
        },
        "moving_cup_every_tick": _stats(moving_cup(120.0, quick)),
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
            fun = lambda y, p=poly: geo.volume_area_below(p, y)  # noqa: E731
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
        wall = np.array(ms[1:])
        rows[f"{name} rtol={tol:g}"] = {
            **_stats((wall, wall)),
            "steps_median": float(np.median(steps[1:])),
            "steps_max": int(max(steps[1:])),
            "residual_max": float(max(resid)),
        }
    eval_ms = _timed(lambda: geo.volume_area_below(polys[len(polys) // 2], 0.05), 200 if quick else 2000)
    base = rows["bisection rtol=1e-09"]["p50"]
    for r in rows.values():
        r["speedup_vs_bisection"] = base / r["p50"]
    return {
        "solvers": rows,
        "volume_eval": _stats(eval_ms),
        "model_warm_solve": _stats(_timed(_model_warm_solve(), 200 if quick else 1000)),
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


def _fall_error(frames: np.ndarray, integrator: str, until: float = 0.3) -> tuple[float, float]:
    """Worst position error (mm) of a drop (v0 = (0.4, 0.1) m/s) over the frames up to ``until``,
    and the run time (ms)."""
    g = np.array([0.0, -9.81])
    x0, v0 = np.zeros(2), np.array([0.4, 0.1])
    exact = lambda t: x0 + v0 * t + 0.5 * g * t * t  # noqa: E731
    t0 = time.perf_counter()
    worst, now = 0.0, 0.0
    if integrator == "seed variable-step Verlet":
        # the seed's form P+ = 2P - P- + g dt^2 with dt the frame time, started naively
        prev, x = x0 - v0 * frames[0], x0.copy()
        for dt in frames:
            x, prev = 2 * x - prev + g * dt * dt, x
            now += dt
            if now > until:
                break
            worst = max(worst, float(np.linalg.norm(x - exact(now))))
    else:
        h = 1 / 120
        stepper = FixedStepper(120.0, 30)
        stepper.due(0.0)
        x, prev, n = x0.copy(), x0 - v0 * h + 0.5 * g * h * h, 0
        for dt in frames:
            now += dt
            if now > until:
                break
            for _ in range(stepper.due(now)):
                x, prev = 2 * x - prev + g * h * h, x
                n += 1
            worst = max(worst, float(np.linalg.norm(x - exact(n * h))))
    return worst * 1e3, (time.perf_counter() - t0) * 1e3


def bench_integration() -> dict:
    rng = np.random.default_rng(1)
    patterns = {
        "60 Hz": np.full(40, 1 / 60),
        "90/45 Hz alternating": np.tile([1 / 90, 1 / 45], 30),
        "random 8-33 ms": rng.uniform(0.008, 0.033, 60),
        "60 Hz + one 100 ms stall": np.concatenate([np.full(6, 1 / 60), [0.1], np.full(30, 1 / 60)]),
    }
    out = {}
    for name, frames in patterns.items():
        for integ in ("seed variable-step Verlet", "fixed 120 Hz + FixedStepper"):
            err, ms = _fall_error(frames, integ)
            out[f"{integ} | {name}"] = {"error_mm": err, "ms": ms}
    return out


def _plots(res: dict, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    fig, ax = plt.subplots(figsize=(6, 4))
    pts = [(v["p50"], max(v["residual_max"], 1e-17), k) for k, v in res["level"]["solvers"].items()]
    for t, e, k in pts:
        ax.scatter(t, e, label=k)
    front = sorted(pts)
    pareto, best = [], np.inf
    for t, e, _ in front:
        if e < best:
            pareto.append((t, e))
            best = e
    ax.plot(*zip(*pareto), "k--", lw=1, label="Pareto front")
    ax.set(
        xlabel="warm solve p50 (ms)",
        ylabel="worst relative residual",
        yscale="log",
        title="Level solve: run time against error",
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "liquid_level_pareto.png", dpi=100)
    files.append("liquid_level_pareto.png")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for k, v in res["integration"].items():
        marker = "o" if k.startswith("seed") else "s"
        ax.scatter(v["ms"], max(v["error_mm"], 1e-6), marker=marker, label=k)
    ax.set(
        xlabel="run time for 0.3 s of fall (ms)",
        ylabel="worst position error (mm)",
        yscale="log",
        title="Particles under frame jitter (errors below 1e-6 mm drawn at 1e-6)",
    )
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "liquid_integration.png", dpi=100)
    files.append("liquid_integration.png")
    plt.close(fig)
    return files


def run(out_dir: Path, quick: bool = False) -> dict:
    """Run the suite; write liquid.json and the plots into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    res = {
        "suite": "liquid",
        "quick": quick,
        "targets_ms": TARGETS_MS,
        "ticks": bench_ticks(quick),
        "level": bench_level(quick),
        "integration": bench_integration(),
    }
    res["plots"] = _plots(res, out_dir)
    (out_dir / "liquid.json").write_text(json.dumps(res, indent=2))
    return res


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
            "busy lab tick, per tick the least of 3 identical runs (passing load dropped)",
            t["busy_own_cost"],
            "p50 <= 1, p99 <= 3",
        ),
        row(
            f"moving cup (the lab's scripted demo, a pose at {t['moving_cup']['pose_hz']:g} Hz, "
            f"{t['moving_cup']['path']})",
            t["moving_cup"],
            "p50 <= 1",
        ),
        row("moving cup, a new pose every tick (120 Hz)", t["moving_cup_every_tick"], "p50 <= 1"),
        row("moving cup in real time, sleeping between ticks as the node does", t["moving_cup_paced"], "p50 <= 1"),
        row("idle scene tick", t["idle"], "<= 0.1"),
        row("warm level solve (model, one more particle)", lv["model_warm_solve"], "<= 0.3"),
        row("one volume + area evaluation", lv["volume_eval"]),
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
    lines += ["", "| integrator, frame pattern | worst error (mm) |", "|---|---|"]
    for k, v in results["integration"].items():
        lines.append(f"| {k} | {v['error_mm']:.3g} |")
    return "\n".join(lines)
