"""`liquidlab bench lab`: the whole lab as it runs, and what it skips when a scene needs less.

Each case is the real `liquidlab launch lab` in a private graph (hub, liquid, colour, render
headless at 1280x720 with config full, and an input node), measured from outside:

- tick time of liquid and colour (`tick_ms` from the hub's registry);
- CPU per node: utime + stime from /proc/PID/stat over a window, as % of one core;
- frames per second (`/render/stats`, and `/render/frame` counts);
- end-to-end latency from an `/input/pose` that teleports the held cup to the first
  `/render/frame` whose `containers_tick` shows it;
- work skipped (issue 8 item 4), each against its baseline from the same run: idle scene CPU,
  diffusion substeps at equilibrium, side buffers with opaque containers or no renderer, heavy
  topic publish counts with no subscriber.

Every window is cut into slices; figures are medians with the min-max over slices.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from liquidlab.nodes.runtime import client
from liquidlab.nodes.runtime import graph as graphs
from liquidlab.tools.bench import case, describe, median_range, spread, write

CLK_TCK = os.sysconf("SC_CLK_TCK")
NODES = ("hub", "liquid", "colour", "render", "script", "mouse", "tracker")
HEAVY = ("/liquid/particles", "/liquid/ripples/", "/colour/surface/", "/colour/side/")
POSES = ((0.05, 0.30, 0.0), (-0.05, 0.30, 0.0))  # two places for the held cup, clear of the tank
START_TIMEOUT_S = 60.0
SETTLE_S = 2.0  # issue 8: idle nodes are judged "after 2 s"
TARGETS = {
    "fps": 59.4,  # the renderer's 60 fps cap held: a 1 s slice counts 59 to 61 frames as the timer jitters
    "liquid_tick_ms_p50": 1.0,
    "colour_tick_ms_p50": 2.0,
    "latency_frames_p50": 2.0,
    "total_cores": 1.5,
    "idle_node_cpu_pct": 2.0,
}


# -- measuring from /proc ----------------------------------------------------------------------


def cpu_seconds(pid: int) -> float:
    """CPU time (utime + stime, seconds) a process has used, from /proc/PID/stat.

    The command name (field 2) may hold spaces and parentheses, so fields are counted after
    its closing parenthesis.
    """
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14 and 15 of proc(5)


def machine_jiffies() -> tuple[int, int]:
    """(busy, total) jiffies of all CPUs together, from the `cpu` line of /proc/stat."""
    values = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    idle = values[3] + values[4]  # idle + iowait
    return sum(values) - idle, sum(values)


class CpuSampler:
    """% of one core used by each process of `pids` (name -> pid) between two calls of `take()`."""

    def __init__(self, pids: dict[str, int]):
        self.pids = dict(pids)
        self._last = self._read()

    def _read(self) -> tuple[float, dict[str, float], tuple[int, int]]:
        return time.monotonic(), {n: cpu_seconds(p) for n, p in self.pids.items()}, machine_jiffies()

    def take(self) -> dict:
        """Per-process % of one core since the last call, and the whole machine in cores."""
        t0, cpu0, (busy0, total0) = self._last
        self._last = t1, cpu1, (busy1, total1) = self._read()
        dt = t1 - t0
        percent = {n: 100.0 * (cpu1[n] - cpu0[n]) / dt for n in self.pids}
        machine = (busy1 - busy0) / max(1, total1 - total0) * (os.cpu_count() or 1)
        return {"cpu_pct": percent, "machine_cores": machine}


# -- a lab in a private graph -------------------------------------------------------------------


class Lab:
    """`liquidlab launch lab` in a graph of its own; a context manager that always stops it.

    `scene` is the scene file as the liquid node's `scene` parameter takes it, `input` and
    `render` the lab's `input:=` (`script` or `none`) and `render:=` (`headless` or `none`);
    `extra` more `name:=value` arguments of `liquidlab launch lab`.
    """

    def __init__(self, scene: str, input: str, render: str, extra: tuple[str, ...] = ()):
        self.graph = f"benchlab{uuid.uuid4().hex[:8]}"
        self.expected = (
            {"liquid", "colour"} | ({"render"} if render != "none" else set()) | ({input} if input != "none" else set())
        )
        self.logs = tempfile.TemporaryDirectory(prefix="liquidlab-benchlab-")
        env = dict(os.environ, LIQUIDLAB_GRAPH=self.graph, LIQUIDLAB_LOG_DIR=self.logs.name, PYTHONUNBUFFERED="1")
        # in real time, as a window runs: lockstep would pace the ticks by the frames
        args = [
            f"scene:={scene}",
            f"input:={input}",
            f"render:={render}",
            *"seconds:=0 out:= stills:= lockstep:=false".split(),
            *extra,
        ]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "liquidlab.tools.cli", "launch", "lab", *args],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )

    def __enter__(self) -> Lab:
        try:
            self.wait_up()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def nodes(self) -> dict[str, dict]:
        """The registry's entries of the lab's nodes, by name."""
        return {n["name"]: n for n in client.query("nodes", self.graph) if n["name"] in NODES}

    def pids(self) -> dict[str, int]:
        """Name -> pid of the hub and every lab node."""
        return {"hub": graphs.hub_pid(self.graph), **{k: v["pid"] for k, v in self.nodes().items()}}

    def wait_up(self) -> None:
        """Wait until every node is registered, liquid ticks and (with a renderer) frames come."""
        end = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"bench lab: the launch exited with {self.proc.returncode}")
            nodes = self._nodes_or_none()
            if (
                nodes
                and self.expected <= set(nodes)
                and nodes["liquid"].get("tick", 0) > 0
                and ("render" not in self.expected or publish_count(nodes["render"], "/render/frame") > 0)
            ):
                return
            time.sleep(0.2)
        raise RuntimeError(f"bench lab: the lab did not come up within {START_TIMEOUT_S:.0f} s")

    def _nodes_or_none(self) -> dict | None:
        try:
            return self.nodes() if graphs.hub_running(self.graph) else None
        except Exception:  # the hub is starting: ask again
            return None

    def close(self) -> None:
        """SIGINT to the launcher (it stops the nodes in order); SIGKILL to what is left."""
        hub = graphs.hub_pid(self.graph)
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        if hub is not None and graphs.hub_pid(self.graph) == hub:
            os.kill(hub, signal.SIGKILL)
        self.logs.cleanup()


def publish_count(node: dict, prefix: str) -> int:
    """Messages a registry entry has published on topics starting with `prefix`."""
    return sum(p["count"] for p in node.get("publishes", []) if p["topic"].startswith(prefix))


# -- a window of samples --------------------------------------------------------------------------


class Probe:
    """The bench's own node in the running lab's graph: it hears `/render/stats` and
    `/render/frame`, and with `containers` keeps every `/liquid/containers` (for the latency)."""

    def __init__(self, lab: Lab, containers: bool = False):
        from liquidlab.messages import topics
        from liquidlab.nodes.runtime.node import Node

        self.node = Node(name="bench_lab", graph_name=lab.graph, auto_hub=False)
        self.fps: list[float] = []
        self.frames: list[tuple[int, int]] = []  # (stamp ns, containers_tick)
        self.states: list = []
        self.pose_pub = self.node.publisher(topics.POSE)
        self.node.subscribe(topics.STATS, lambda m: self.fps.append(m.fps), policy="all")
        self.node.subscribe(
            topics.FRAME, lambda m: self.frames.append((m.header.stamp, m.containers_tick)), policy="all"
        )
        if containers:
            self.node.subscribe(topics.CONTAINERS, self.states.append, policy="all")
        end = time.monotonic() + 5
        while not self.node.hub_connected and time.monotonic() < end:
            self.node.spin_once(0.05)
        self.node.spin(0.3)  # slow joiner: let the subscriptions reach the publishers

    def close(self) -> None:
        self.node.close()


def sample(lab: Lab, probe: Probe, slices: int, slice_s: float) -> list[dict]:
    """`slices` samples of `slice_s` each: CPU, tick times, work counters, publish counts, fps."""
    sampler = CpuSampler(lab.pids())
    before = lab.nodes()
    out = []
    for _ in range(slices):
        probe.fps.clear()
        probe.node.spin(slice_s)
        s = sampler.take()
        after = lab.nodes()
        s.update(_registry_deltas(before, after, slice_s), stats_fps=probe.fps[-1] if probe.fps else None)
        out.append(s)
        before = after
    return out


def _registry_deltas(before: dict, after: dict, dt: float) -> dict:
    """What changed in the registry over one slice: tick times, work, publish counts and fps."""
    colour_b, colour_a = before.get("colour", {}), after.get("colour", {})
    work_b, work_a = colour_b.get("work", {}), colour_a.get("work", {})
    counts = {t: sum(publish_count(after[n], t) - publish_count(before.get(n, {}), t) for n in after) for t in HEAVY}
    frames = publish_count(after.get("render", {}), "/render/frame") - publish_count(
        before.get("render", {}), "/render/frame"
    )
    ticks = {n: after[n]["tick_ms"] for n in ("liquid", "colour") if "tick_ms" in after.get(n, {})}
    return {
        "tick_ms_p50": {n: t["p50"] for n, t in ticks.items()},
        "tick_ms_p99": {n: t["p99"] for n, t in ticks.items()},
        # the tick's own CPU: the wall time less what it waited for a core
        "tick_cpu_ms_p50": {n: t["cpu_p50"] for n, t in ticks.items() if "cpu_p50" in t},
        "substeps": work_a.get("substeps", 0) - work_b.get("substeps", 0),
        # % of a core spent saving snapshots (DESIGN 2.4), per node that keeps any
        "snapshot_pct": {
            n: (snapshot_us(a) - snapshot_us(before.get(n, {}))) / 1e4 / dt for n, a in after.items() if snapshot_us(a)
        },
        "side_buffers": work_a.get("side_buffers", 0),
        "heavy_published": counts,
        "frame_fps": frames / dt,
        "view_published": publish_count(after.get("render", {}), "/render/view"),
        "deliveries": {n: deliveries(before, after, n) for n in ("render", "colour")},
        # colour steps once per /liquid/containers it takes (`latest`): fewer than liquid's
        # ticks when it falls behind, and then each of its ticks covers several
        "ticks_per_s": {
            "liquid": (after.get("liquid", {}).get("tick", 0) - before.get("liquid", {}).get("tick", 0)) / dt,
            "colour": (publish_count(colour_a, "/colour/summary") - publish_count(colour_b, "/colour/summary")) / dt,
        },
    }


def snapshot_us(node: dict) -> int:
    """CPU time (µs) a node has spent keeping its state recoverable, from its registry entry."""
    return node.get("counters", {}).get("snapshot_cpu_us", 0)


def deliveries(before: dict, after: dict, node: str) -> dict[str, int]:
    """Messages a node's callbacks got per topic between two registry snapshots (what woke it)."""

    def got(entry):
        return {s["topic"]: s.get("delivered", 0) for s in entry.get(node, {}).get("subscribes", [])}

    b, a = got(before), got(after)
    return {t: n - b.get(t, 0) for t, n in a.items() if n - b.get(t, 0)}


def summarise(samples: list[dict], slice_s: float = 1.0) -> dict:
    """Per-slice samples (each `slice_s` long) -> medians and min-max over slices."""

    def per_ticker(key):
        return {n: spread(s.get(key, {}).get(n) for s in samples) for n in ("liquid", "colour")}

    return {
        "cpu_pct": {n: spread(s["cpu_pct"][n] for s in samples) for n in samples[0]["cpu_pct"]},
        "total_cores": spread(sum(s["cpu_pct"].values()) / 100 for s in samples),
        "machine_cores": spread(s["machine_cores"] for s in samples),
        "other_cores": spread(s["machine_cores"] - sum(s["cpu_pct"].values()) / 100 for s in samples),
        **{key: per_ticker(key) for key in ("tick_ms_p50", "tick_ms_p99", "tick_cpu_ms_p50", "ticks_per_s")},
        "fps": spread(s["stats_fps"] for s in samples),
        "frame_fps": spread(s["frame_fps"] for s in samples),
        "substeps_per_s": spread(s["substeps"] for s in samples),
        # extra CPU for snapshots, % of the node's CPU without them
        "snapshot_cost": {
            n: spread(100 * p / (s["cpu_pct"][n] - p) for s in samples if (p := s["snapshot_pct"].get(n)) is not None)
            for n in samples[0].get("snapshot_pct", {})
        },
        "substeps_total": sum(s["substeps"] for s in samples),
        "side_buffers": samples[-1]["side_buffers"],
        "view_published": samples[-1]["view_published"],
        "heavy_published": {t: sum(s["heavy_published"][t] for s in samples) for t in HEAVY},
        "deliveries_per_s": {
            n: _rates([s["deliveries"][n] for s in samples], len(samples) * slice_s)
            for n in samples[0].get("deliveries", {})
        },
    }


def _rates(counts: list[dict[str, int]], seconds: float) -> dict[str, float]:
    """Per-topic counts of every slice -> messages per second over all of them."""
    topics_ = {t for c in counts for t in c}
    return {t: sum(c.get(t, 0) for c in counts) / seconds for t in sorted(topics_)}


# -- end-to-end latency ---------------------------------------------------------------------------


def latency(probe: Probe, repeats: int) -> dict:
    """Teleport the held cup `repeats` times; ms from each pose to the first frame showing it.

    Also split: pose -> the `/liquid/containers` state that first shows it (its header stamp),
    and that state -> the frame.
    """
    from liquidlab.messages import Pose

    rng = np.random.default_rng(0)
    total, to_state = [], []
    for i in range(-1, repeats):  # the first pose moves the cup off its scene position: not timed
        target = np.array(POSES[i % 2])
        msg = Pose(target="cup", position=target, orientation=np.array([1.0, 0.0, 0.0, 0.0]))
        probe.states.clear()
        probe.frames.clear()
        probe.pose_pub.publish(msg)
        shown = _first_frame_showing(probe, target, msg.header.stamp)
        if shown is not None and i >= 0:
            total.append((shown[1] - msg.header.stamp) / 1e6)
            to_state.append((shown[0] - msg.header.stamp) / 1e6)
        probe.node.spin(rng.uniform(0.1, 0.3))  # not phase-locked to the frame timer
    fps = spread(probe.fps)
    period = 1000.0 / fps["median"] if fps else None
    return {
        "repeats": repeats,
        "shown": len(total),
        "ms": _percentiles(total),
        "pose_to_state_ms": _percentiles(to_state),
        "state_to_frame_ms": _percentiles(np.subtract(total, to_state)),
        "frames": _percentiles(np.divide(total, period)) if period else None,
        "frame_ms": period,
    }


def _first_frame_showing(probe: Probe, target: np.ndarray, sent: int, timeout_s: float = 2.0) -> tuple[int, int] | None:
    """(state stamp, frame stamp): the first state showing `target`, the first frame showing it."""

    def shows(state) -> bool:
        return any(c.name == "cup" and np.allclose(c.base, target, atol=1e-9) for c in state.containers)

    state = None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        probe.node.spin_once(0.002)
        state = state or next(filter(shows, probe.states), None)
        if state is not None:
            stamp = next((t for t, k in probe.frames if k >= state.tick and t >= sent), None)
            if stamp is not None:
                return state.header.stamp, stamp
    return None


def _percentiles(values) -> dict | None:
    """p50, p99, min, max and n of the values (ms or frame periods), None if there are none."""
    return describe(values, "p50", "p99", "min", "max") if len(values) else None


# -- the cases ------------------------------------------------------------------------------------

CASES = {  # name -> (scene, input, render)
    "busy": ("launch/scenes/lab.toml", "script", "headless"),
    "idle": ("launch/scenes/idle.toml", "none", "headless"),
    "opaque": ("launch/scenes/opaque.toml", "script", "headless"),
    "no_render": ("launch/scenes/lab.toml", "script", "none"),
}
LATENCY_CASE = ("launch/scenes/lab.toml", "none", "headless")  # the bench's poses move the cup


def measure_case(lab_case: tuple[str, str, str], slices: int, slice_s: float, repeats: int = 0) -> dict:
    """Run one case's lab (scene, input, render), settle, sample a window; latency if `repeats`."""
    with Lab(*lab_case) as lab:
        probe = Probe(lab, containers=repeats > 0)
        try:
            probe.node.spin(SETTLE_S)
            result = summarise(sample(lab, probe, slices, slice_s), slice_s)
            if repeats:
                result["latency"] = latency(probe, repeats)
        finally:
            probe.close()
    return result


def findings(r: dict) -> dict:
    """Issue 8's targets and item 4's savings, each as a figure, its baseline and whether it holds."""
    busy, idle, none_ = r["busy"], r["idle"], r["no_render"]
    lat = r["latency"]["latency"]
    idle_cpu = {n: v["median"] for n, v in idle["cpu_pct"].items()}
    return {
        "fps": busy["fps"]["median"] if busy["fps"] else None,
        "liquid_tick_ms_p50": busy["tick_ms_p50"]["liquid"]["median"],
        "colour_tick_ms_p50": busy["tick_ms_p50"]["colour"]["median"],
        "latency_frames_p50": lat["frames"]["p50"] if lat["frames"] else None,
        "total_cores": busy["total_cores"]["median"],
        "idle_cpu_pct": idle_cpu,
        "idle_over_busy": {
            n: v / busy["cpu_pct"][n]["median"] if busy["cpu_pct"].get(n, {}).get("median") else None
            for n, v in idle_cpu.items()
        },
        "idle_nodes_over_2pct": sorted(n for n, v in idle_cpu.items() if v > TARGETS["idle_node_cpu_pct"]),
        "substeps_idle_vs_busy": (idle["substeps_total"], busy["substeps_total"]),
        "side_buffers": {name: r[name]["side_buffers"] for name in ("busy", "opaque", "no_render")},
        "view_published_no_render": none_["view_published"],
        "heavy_no_render_vs_busy": {t: (none_["heavy_published"][t], busy["heavy_published"][t]) for t in HEAVY},
    }


def run(out_dir: Path, quick: bool = False) -> dict:
    """Run every case one after the other (never overlapping); write lab.json; return the results."""
    slices, slice_s, repeats = (3, 1.0, 8) if quick else (8, 1.0, 20)
    results = {
        "suite": "lab",
        "quick": quick,
        "slice_s": slice_s,
        "slices": slices,
        "settle_s": SETTLE_S,
        "resolution": [1280, 720],
        "config": "full",
        "targets": TARGETS,
        "loadavg_before": os.getloadavg(),
    }
    for name, lab_case in CASES.items():
        results[name] = case(name, measure_case, lab_case, slices, slice_s)
    results["latency"] = case("latency", measure_case, LATENCY_CASE, 2, slice_s, repeats)
    results["findings"] = findings(results)
    results["loadavg_after"] = os.getloadavg()
    return write(out_dir, "lab", results)


_f = median_range


def _pct(p: dict | None, key: str, digits: int = 1) -> str:
    """One percentile of a `_percentiles` dict, or a dash."""
    return "–" if not p else f"{p[key]:.{digits}f}"


def _target_rows(r: dict) -> list[str]:
    busy, lat = r["busy"], r["latency"]["latency"]
    tick = {
        n: f"{_f(busy['tick_ms_p50'][n], 2)} / {_f(busy['tick_ms_p99'][n], 2)}; "
        f"CPU p50 {_f(busy.get('tick_cpu_ms_p50', {}).get(n), 2)}"
        for n in ("liquid", "colour")
    }
    return [
        "| measure (busy lab: 1280x720 full, script input) | median (min–max over slices) | target |",
        "|---|---|---|",
        f"| render fps (`/render/stats`) | {_f(busy['fps'])} | its cap, 60 (≥ {TARGETS['fps']:g}) |",
        f"| liquid tick p50 / p99 (ms, wall); its own CPU p50 | {tick['liquid']} | p50 ≤ 1 |",
        f"| colour tick p50 / p99 (ms, wall); its own CPU p50 | {tick['colour']} | p50 ≤ 2 |",
        f"| ticks per second: liquid / colour | {_f(busy['ticks_per_s']['liquid'], 0)} / "
        f"{_f(busy['ticks_per_s']['colour'], 0)} | |",
        f"| pose → frame latency p50 / p99 (ms), bench poses, n = {(lat['ms'] or {}).get('n', 0)} | "
        f"{_pct(lat['ms'], 'p50')} / {_pct(lat['ms'], 'p99')} | |",
        f"| … pose → liquid state p50 / state → frame p50 (ms) | {_pct(lat['pose_to_state_ms'], 'p50')} / "
        f"{_pct(lat['state_to_frame_ms'], 'p50')} | |",
        f"| … in frame periods p50 / p99 | {_pct(lat['frames'], 'p50', 2)} / {_pct(lat['frames'], 'p99', 2)} "
        "| p50 ≤ 2 |",
        f"| all lab nodes (cores) | {_f(busy['total_cores'], 2)} | ≤ 1.5 |",
        f"| rest of the machine meanwhile (cores) | {_f(busy['other_cores'], 2)} | |",
    ]


def _cpu_rows(r: dict) -> list[str]:
    busy, idle, ratios = r["busy"], r["idle"], r["findings"]["idle_over_busy"]
    rows = [
        "| node | CPU busy lab (% of a core) | CPU idle scene (%) | idle / busy | idle target "
        "| snapshots, busy (extra CPU; target ≤ 5 %) |",
        "|---|---|---|---|---|---|",
    ]
    cost = busy.get("snapshot_cost", {})
    for n, v in busy["cpu_pct"].items():
        ratio = ratios.get(n)
        kept = f"{_f(cost[n], 2)} %" if cost.get(n) else "–"
        rows.append(
            f"| {n} | {_f(v)} | {_f(idle['cpu_pct'].get(n))} | {'–' if ratio is None else f'×{ratio:.2f}'} | ≤ 2 % "
            f"| {kept} |"
        )
    rows.append(
        f"| all (cores) | {_f(busy['total_cores'], 2)} | {_f(idle['total_cores'], 2)} | "
        f"×{idle['total_cores']['median'] / busy['total_cores']['median']:.2f} | | |"
    )
    return rows


def _wakes(rates: dict[str, float]) -> str:
    """`total/s (topic n, ...)` for the messages a node's callbacks got."""
    return f"{sum(rates.values()):.0f}/s (" + ", ".join(f"`{t}` {n:.0f}" for t, n in rates.items()) + ")"


def _saving_rows(r: dict) -> list[str]:
    f = r["findings"]
    side = f["side_buffers"]
    rows = [
        "| saving (item 4) | case | baseline (busy lab) |",
        "|---|---|---|",
        f"| colour diffusion substeps over the window | idle: {f['substeps_idle_vs_busy'][0]} | "
        f"{f['substeps_idle_vs_busy'][1]} |",
        f"| side buffers computed | opaque: {side['opaque']}, no renderer: {side['no_render']} | {side['busy']} |",
        f"| colour CPU (% of a core) | opaque: {_f(r['opaque']['cpu_pct']['colour'])}, no renderer: "
        f"{_f(r['no_render']['cpu_pct']['colour'])} | {_f(r['busy']['cpu_pct']['colour'])} |",
    ]
    rows += [
        f"| `{t}*` messages published, no renderer | {n} | {b} |" for t, (n, b) in f["heavy_no_render_vs_busy"].items()
    ]
    for n, idle in r["idle"].get("deliveries_per_s", {}).items():
        busy = sum(r["busy"]["deliveries_per_s"][n].values())
        rows.append(f"| messages delivered to {n} (each wakes it) | idle: {_wakes(idle)} | {busy:.0f}/s |")
    return rows


def table(r: dict) -> str:
    """Three Markdown tables: the lab against issue 8's targets, CPU per node, item 4's savings."""
    return "\n".join(_target_rows(r) + [""] + _cpu_rows(r) + [""] + _saving_rows(r))


def misses(r: dict) -> list[str]:
    """The issue's targets the busy lab missed (`findings` against `TARGETS`), each with its figure."""
    f = r["findings"]
    bounds = (  # (what, figure, target, whether the figure must stay below it)
        ("render fps", f["fps"], TARGETS["fps"], False),
        ("liquid tick p50 (ms)", f["liquid_tick_ms_p50"], TARGETS["liquid_tick_ms_p50"], True),
        ("colour tick p50 (ms)", f["colour_tick_ms_p50"], TARGETS["colour_tick_ms_p50"], True),
        ("pose → frame p50 (frame periods)", f["latency_frames_p50"], TARGETS["latency_frames_p50"], True),
        ("all lab nodes (cores)", f["total_cores"], TARGETS["total_cores"], True),
    )
    out = [
        f"{what} {'none measured' if value is None else f'{value:.3g}'} {'>' if below else '<'} {target:g}"
        for what, value, target, below in bounds
        if value is None or (value > target if below else value < target)
    ]
    return out + [
        f"idle scene: {name} above {TARGETS['idle_node_cpu_pct']:g} % CPU" for name in f["idle_nodes_over_2pct"]
    ]
