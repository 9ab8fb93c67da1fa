"""`liquidlab bench graph`: the node API through the hub against raw pyzmq, in the same run.

Cases (each in fresh processes, interleaved over runs, so noise hits all alike):

- latency of 1 KB messages, one every 2 ms: raw PUB->SUB direct, raw through a `zmq.proxy`
  process, and the node API through the hub (encode, route, decode, validate, callback);
- the same three at once, interleaved, with a fourth: raw pyzmq ends through the hub (what the
  hub's hop costs apart from the node API). Every process of the four up together, each case
  sending in its own quarter of the 2 ms period (the busier machine of a running graph, where
  the hops are paired message by message rather than repeat by repeat);
- throughput of 400 KB arrays sent back to back (a SurfaceColour: its rgba, 400 KB, and its
  mask, 25 KB; the raw senders send the same two arrays): raw through a proxy against the node
  API (the raw proxy also with two I/O threads, one per side, as the hub has: the ratio the
  issue asks for is against the plain one, the other shows what the I/O threads alone give);
- `topic hz` (the real CLI process) against the publisher's own count, for 1 kHz small messages
  and 120 Hz 400 KB messages;
- the node API's latency and throughput again with the hub on tcp loopback ($LIQUIDLAB_HUB),
  plain and with CURVE keys ($LIQUIDLAB_KEYS), against the same over ipc.

Latency is one-way, from CLOCK_MONOTONIC (shared by all processes on the host) carried in the
message to its arrival in the receiver's callback.
"""

from __future__ import annotations

import contextlib
import gc
import json
import multiprocessing as mp
import operator
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from liquidlab.tools import bench
from liquidlab.tools.bench import describe, median_range, spread, wait_until, write

N_LATENCY = 400
INTERVAL_S = 0.002
N_THROUGHPUT = 1000  # a window of a few hundred ms: one VM stall of ~80 ms moves it less
SMALL = 1024
BIG_SHAPE = (160, 160, 4)  # 409,600 bytes of float32
# Senders stay up until _run_case ends them, once the receiver has reported: one that exited
# early lost what its I/O thread still held (the last 30-100 arrays of a burst over CURVE, which
# takes seconds to encrypt; once, the raw sender's).
HOLD_S = 30.0
HWM = 100_000  # every raw socket's, as the raw sender's and receiver's: the proxy's too
# Each case runs this many times, in fresh processes, cases interleaved: where the VM puts a
# case's threads decides much of its figure, so single repeats scatter widely. About 5 minutes.
REPEATS = 9


# -- raw pyzmq ---------------------------------------------------------------------------------


def _raw_proxy(front, back, ready, io_threads=1):
    import zmq

    from liquidlab.nodes.runtime import hub

    ctx = zmq.Context(io_threads=io_threads)
    xsub, xpub = ctx.socket(zmq.XSUB), ctx.socket(zmq.XPUB)
    xsub.setsockopt(zmq.RCVHWM, HWM)
    xpub.setsockopt(zmq.SNDHWM, HWM)
    if io_threads == 2:  # the hub's layout
        xsub.setsockopt(zmq.AFFINITY, hub.PUBLISHERS_SIDE)
        xpub.setsockopt(zmq.AFFINITY, hub.SUBSCRIBERS_SIDE)
    xsub.bind(front)
    xpub.bind(back)
    ready.set()
    try:
        zmq.proxy(xsub, xpub)
    except zmq.ContextTerminated:
        pass


def _surface_arrays() -> tuple[np.ndarray, np.ndarray]:
    """The throughput cases' arrays, raw and node API alike: a SurfaceColour's rgba (409,600
    bytes of float32) and its mask (25,600 bytes)."""
    return np.zeros(BIG_SHAPE, np.float32), np.ones(BIG_SHAPE[:2], bool)


def _raw_sender(endpoint, bind, n, interval, big, go, slot=None):
    import zmq

    sock = zmq.Context.instance().socket(zmq.PUB)
    sock.setsockopt(zmq.SNDHWM, HWM)
    (sock.bind if bind else sock.connect)(endpoint)
    go.wait()
    time.sleep(0.5)
    # Latency: one frame of 1,024 bytes (the node API's message holds 1,036 in two arrays, in its
    # payload frame).
    # Throughput: the node API's own two arrays.
    payload = list(_surface_arrays()) if big else [np.zeros(SMALL // 4, np.float32)]
    for k in range(n):
        if slot:
            _wait_turn(slot, k, interval, time.sleep)
        sock.send_multipart([b"t", time.monotonic_ns().to_bytes(8, "little"), *payload], copy=False)
        if interval and not slot:
            time.sleep(interval)
    time.sleep(HOLD_S)


def _wait_turn(slot, k: int, interval: float, wait) -> None:
    """Wait for message k's turn in an interleaved run: `slot` is (the start, a shared
    multiprocessing Value of monotonic ns that is 0 until every case is connected, and this
    case's offset in ns), the turn start + offset + k * interval; `wait(s)` waits (sleep or spin)."""
    start, offset = slot
    while not start.value:
        wait(0.01)
    due = start.value + offset + k * round(interval * 1e9)
    while (left := due - time.monotonic_ns()) > 0:
        wait(left / 1e9)


def _raw_receiver(endpoint, bind, n, out, go):
    import zmq

    sock = zmq.Context.instance().socket(zmq.SUB)
    sock.setsockopt(zmq.RCVHWM, HWM)
    sock.setsockopt(zmq.SUBSCRIBE, b"t")
    (sock.bind if bind else sock.connect)(endpoint)
    go.set()
    lat, arrivals = [], []
    sock.RCVTIMEO = 5000
    try:
        for _ in range(n):
            frames = sock.recv_multipart(copy=False)
            now = time.monotonic_ns()
            arrivals.append(now)
            lat.append(now - int.from_bytes(frames[1].bytes, "little"))
    except Exception:
        pass
    out.put(_received(lat, arrivals))


def _received(lat: list[int], arrivals: list[int]) -> dict:
    """What a receiver reports: latencies (µs), the count, and the rate from the first arrival
    to the last (not to when it gave up waiting for messages that never came: count says so)."""
    span_s = (arrivals[-1] - arrivals[0]) / 1e9 if len(arrivals) > 1 else 0.0
    return {"lat_us": [x / 1e3 for x in lat], "count": len(lat), "rate": (len(lat) - 1) / span_s if span_s > 0 else 0.0}


# -- node API ----------------------------------------------------------------------------------


def _hub(graph):
    from liquidlab.nodes.runtime import hub

    hub.main(graph_name=graph)


def _messages(big: bool, particles: int):
    """The bench topic's message type, and a function making a new message of it: a SurfaceColour
    of `_surface_arrays` (big) or `particles` particles (37: 1,036 bytes of arrays)."""
    from liquidlab.messages import Particles, SurfaceColour

    rgba, mask = _surface_arrays()
    pos, col = np.zeros((particles, 3), np.float32), np.zeros((particles, 4), np.float32)
    if big:
        return SurfaceColour, lambda: SurfaceColour(origin=np.zeros(3), spacing=0.003, rgba=rgba, mask=mask)
    return Particles, lambda: Particles(positions=pos, colours=col)


def _node_sender(graph, n, interval, big, go, slot=None):
    from liquidlab.nodes.runtime.node import Node
    from liquidlab.nodes.runtime.run import close_process_node

    node = Node(name="bench_tx", graph_name=graph, auto_hub=False)
    kind, message = _messages(big, 37)
    pub = node.publisher("/bench/data", kind)
    gc.freeze()  # as `liquidlab run` does for every node
    go.wait()
    node.spin(0.8)
    for k in range(n):
        if slot:
            _wait_turn(slot, k, interval, _turn_wait(node))
        msg = message()
        msg.header.stamp = time.monotonic_ns()  # the bench's clock, for one-way latency
        pub.publish(msg)
        if interval and not slot:
            node.spin_once(interval)
    node.spin(HOLD_S)
    close_process_node(node)


def _turn_wait(node):
    """A node sender's wait for its turn (`_wait_turn`): the node spins for all but the last ms
    and sleeps the rest. `spin_once` rounds a wait up to whole ms (no busy loop under 1 ms), so
    spinning to the turn sent up to 1 ms late, into another case's share of the period: beside a
    busy core, with four cases interleaved, that put the node API 150 µs behind the hub's hop."""

    def wait(seconds: float) -> None:
        if seconds > 0.002:
            node.spin_once(seconds - 0.001)  # ceil(ms - 1) < ms: it returns before the turn
        else:
            time.sleep(seconds)

    return wait


def _node_receiver(graph, n, out, go):
    from liquidlab.nodes.runtime.node import Node

    node = Node(name="bench_rx", graph_name=graph, auto_hub=False)
    lat, arrivals = [], []

    def got(msg):
        now = time.monotonic_ns()
        arrivals.append(now)
        lat.append(now - msg.header.stamp)

    node.subscribe("/bench/data", got, policy="all")
    gc.freeze()  # as `liquidlab run` does for every node
    end = time.monotonic() + 3
    while not node.hub_connected and time.monotonic() < end:
        node.spin_once(0.05)
    go.set()
    end = time.monotonic() + 30
    while len(lat) < n and time.monotonic() < end:
        node.spin_once(0.1)
        if arrivals and time.monotonic_ns() - arrivals[0] > 25e9:
            break
    out.put(_received(lat, arrivals))
    node.close()


def _run_case(case: str, n: int, interval: float, big: bool) -> dict:
    """One case in fresh processes, sending at its own pace: its receiver's report."""
    return _run_cases((case,), n, interval, big)[case]


def _run_cases(cases: tuple[str, ...], n: int, interval: float, big: bool) -> dict:
    """`cases` in fresh processes: {case: its receiver's report}. Several cases (the interleaved
    run, on ipc) all start together, each sending in its own share of `interval`."""
    ctx = mp.get_context("spawn")
    start = ctx.Value("q", 0)
    outs = {case: ctx.Queue() for case in cases}
    procs: list[mp.process.BaseProcess] = []
    directory = Path(tempfile.mkdtemp(prefix="liquidlab-bench-"))
    share_ns = round(interval * 1e9) // len(cases)
    try:
        with _transport(cases[0] if len(cases) == 1 else "node", directory):  # children copy os.environ
            # Held to the end: a spawned child rebuilds an event from its name when it starts,
            # which fails once the parent has let it go.
            receivers_up = [
                _start_case(ctx, case, directory, n, interval, big, outs[case], procs, slot)
                for i, case in enumerate(cases)
                for slot in [(start, i * share_ns) if len(cases) > 1 else None]
            ]
        for up in receivers_up:
            up.wait(10)
        # The senders wait 0.5 s (raw) and 0.8 s (node API) once their receiver is up.
        start.value = time.monotonic_ns() + 1_500_000_000
        return {case: q.get(timeout=60) for case, q in outs.items()}
    finally:
        for p in procs:
            p.terminate()
            p.join(5)
        shutil.rmtree(directory)


def fan_out(subscribers: int, n: int, interval: float) -> dict:
    """One node publishing ``n`` 1 KB messages, one every ``interval`` s, to ``subscribers`` node
    receivers through the hub, each in its own process: the one-way latency over every
    delivery as p25 / p50 / p75 (ms), the fewest any receiver got, and the hub's CPU time per
    message published (ms, from /proc)."""
    from liquidlab.nodes.runtime import graph as g

    ctx = mp.get_context("spawn")
    outs = [ctx.Queue() for _ in range(subscribers)]
    ups = [ctx.Event() for _ in range(subscribers)]  # held to the end (see _run_cases)
    go = ctx.Event()
    procs: list[mp.process.BaseProcess] = []
    graph = f"bench{uuid.uuid4().hex[:8]}"

    def start(target, *args):
        process = ctx.Process(target=target, args=args)
        process.start()
        procs.append(process)
        return process

    try:
        with _transport("node", Path(tempfile.gettempdir())):
            hub = start(_hub, graph)
            wait_until(lambda: g.hub_running(graph), 5, "the hub did not start")
            for out, up in zip(outs, ups):
                start(_node_receiver, graph, n, out, up)
            for up in ups:
                up.wait(10)
            start(_node_sender, graph, n, interval, False, go)
        before = _cpu_s(hub.pid)
        go.set()
        reports = [q.get(timeout=120) for q in outs]
        hub_cpu = _cpu_s(hub.pid) - before
    finally:
        for p in procs:
            p.terminate()
            p.join(5)
    lat = np.concatenate([r["lat_us"] for r in reports]) / 1e3
    p25, p50, p75 = np.percentile(lat, [25, 50, 75])
    return {
        "p25": float(p25),
        "p50": float(p50),
        "p75": float(p75),
        "received_min": min(r["count"] for r in reports),
        "hub_cpu_ms_per_message": hub_cpu * 1e3 / n,
    }


def _cpu_s(pid: int) -> float:
    """User and system CPU time (s) of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


SEQUENTIAL = ("direct", "proxy", "node", "node_tcp", "node_curve")  # the latency cases run one at a time
INTERLEAVED = ("direct", "proxy", "hub", "node")  # the latency cases run at once


def _start_case(ctx, case: str, directory: Path, n: int, interval: float, big: bool, out, procs: list, slot=None):
    """Start one case's processes (its proxy or hub first, then receiver and sender), with
    endpoints in `directory`, each added to `procs` as it starts; the receiver reports on `out`.
    Returns the event its receiver sets once it is up."""
    from liquidlab.nodes.runtime import graph as g

    go, ready = ctx.Event(), ctx.Event()
    a, b = f"ipc://{directory}/a", f"ipc://{directory}/b"

    def start(target, *args):
        process = ctx.Process(target=target, args=args)
        process.start()
        procs.append(process)

    if case == "direct":
        a = f"ipc://{directory}/direct"
        start(_raw_receiver, a, True, n, out, go)
        start(_raw_sender, a, False, n, interval, big, go, slot)
    elif case in ("proxy", "proxy2"):
        start(_raw_proxy, a, b, ready, 2 if case == "proxy2" else 1)
        ready.wait(5)
        start(_raw_receiver, b, False, n, out, go)
        start(_raw_sender, a, False, n, interval, big, go, slot)
    else:
        graph = f"bench{uuid.uuid4().hex[:8]}"
        start(_hub, graph)
        wait_until(lambda: g.hub_running(graph), 5, "the hub did not start")
        if case == "hub":  # raw pyzmq at both ends: the hub's own hop, without the node API
            hub_ends = g.endpoints(graph)
            start(_raw_receiver, hub_ends.subscribe, False, n, out, go)
            start(_raw_sender, hub_ends.publish, False, n, interval, big, go, slot)
        else:
            start(_node_receiver, graph, n, out, go)
            start(_node_sender, graph, n, interval, big, go, slot)
    return go


@contextlib.contextmanager
def _transport(case: str, directory: Path):
    """$LIQUIDLAB_HUB on tcp loopback for `node_tcp` and `node_curve`, and CURVE keys made in
    `directory` for `node_curve`, while the case's processes start (the others on ipc, whatever
    the shell has set)."""
    from liquidlab.nodes.runtime import graph as g
    from liquidlab.nodes.runtime import keys

    saved = {k: os.environ.pop(k, None) for k in (g.HUB_ENV, keys.KEYS_ENV)}  # ipc unless asked
    if case in ("node_tcp", "node_curve"):
        os.environ[g.HUB_ENV] = f"tcp://127.0.0.1:{g.free_tcp_port()}"
    if case == "node_curve":
        keys.create(directory / "keys")
        os.environ[keys.KEYS_ENV] = str(directory / "keys")
    try:
        yield
    finally:
        for k, v in saved.items():
            os.environ.pop(k, None)
            if v is not None:
                os.environ[k] = v


def _hz_case(rate: float, big: bool, seconds: float) -> dict:
    """`liquidlab topic hz` as a process against a publisher's own count of what it sent."""
    ctx = mp.get_context("spawn")
    graph = f"benchhz{uuid.uuid4().hex[:8]}"
    hub = ctx.Process(target=_hub, args=(graph,))
    hub.start()
    out = ctx.Queue()
    pub = ctx.Process(target=_paced_sender, args=(graph, rate, big, seconds + 3.0, out))
    pub.start()
    time.sleep(1.5)
    hz = subprocess.run(
        [sys.executable, "-m", "liquidlab.tools.cli", "topic", "hz", "/bench/paced"]
        + f"--duration {seconds} --window {seconds} --json".split(),
        capture_output=True,
        text=True,
        env=dict(os.environ, LIQUIDLAB_GRAPH=graph),
        timeout=seconds + 30,
    )
    truth = out.get(timeout=seconds + 30)
    pub.join(5)
    hub.terminate()
    hub.join(5)
    measured = json.loads(hz.stdout.splitlines()[-1])
    return {
        "target_hz": rate,
        "publisher_hz": truth,
        "topic_hz": measured["rate_hz"],
        "error": abs(measured["rate_hz"] - truth) / truth,
        "gaps": measured["gaps"],
    }


def _paced_sender(graph, rate, big, seconds, out):
    from liquidlab.nodes.runtime.node import Node

    node = Node(name="bench_paced", graph_name=graph, auto_hub=False)
    kind, message = _messages(big, 8)
    pub = node.publisher("/bench/paced", kind)
    node.spin(0.5)
    start = time.monotonic()
    sent, t_first, t_last = 0, None, None
    while time.monotonic() - start < seconds:
        due = start + sent / rate
        while time.monotonic() < due:
            node.spin_once(max(0.0, due - time.monotonic()) if due - time.monotonic() > 0.002 else 0)
        pub.publish(message())
        t_last = time.time_ns()
        t_first = t_first or t_last
        sent += 1
    out.put((sent - 1) / ((t_last - t_first) / 1e9))
    node.close()


def _latency_round(n: int) -> dict[str, dict]:
    """Every latency case once: the sequential ones, then the interleaved ones together."""
    reports = {case: _run_case(case, n, INTERVAL_S, big=False) for case in SEQUENTIAL}
    return reports | {f"{case}_interleaved": r for case, r in _run_cases(INTERLEAVED, n, INTERVAL_S, False).items()}


def run(out_dir: Path, quick: bool = False) -> dict:
    n = 150 if quick else N_LATENCY
    lat: dict[str, list[dict]] = {c: [] for c in SEQUENTIAL + tuple(f"{c}_interleaved" for c in INTERLEAVED)}
    tput: dict[str, list[float]] = {c: [] for c in ("proxy", "proxy2", "node", "node_tcp", "node_curve")}
    received: dict[str, list[int]] = {c: [] for c in tput}  # of N_THROUGHPUT sent: fewer means drops (none expected)
    repeats = 2 if quick else REPEATS
    for i in range(repeats):
        reports = bench.case(f"latency, round {i + 1}/{repeats}", _latency_round, n)
        for case, r in reports.items():
            lat[case].append(describe(r["lat_us"][10:]) | {"count": r["count"]})  # the first few: connection set-up
        for case in tput:
            r = bench.case(f"{case} throughput", _run_case, case, N_THROUGHPUT // (2 if quick else 1), 0.0, big=True)
            tput[case].append(r["rate"])
            received[case].append(r["count"])
    hz = [_hz_case(1000.0, False, 3.0 if quick else 5.0), _hz_case(120.0, True, 3.0 if quick else 5.0)]
    return write(out_dir, "graph", summarise(lat, tput, received, hz, n))


# The node API's targets: its 1 KB latency p50 over the raw proxy's and over raw direct's (at
# most), its p99 (µs, at most), its 400 KB throughput over the raw proxy's (at least), and
# `topic hz`'s relative error against the publisher's own count (at most).
TARGETS = {
    "node_p50_over_proxy_p50": 1.5,
    "node_p50_over_direct_p50": 2.0,
    "node_p99_us": 2000,
    "node_tput_over_proxy_tput": 0.6,
    "topic_hz_error": 0.01,
}

# Figures of two cases paired repeat by repeat (the cases of one repeat ran side by side in
# time): name -> (case, case, figure); a ratio, or a difference (µs) where the name ends in _us.
PAIRED = {
    "node_p50_over_proxy_p50": ("node", "proxy", "p50"),
    "node_p50_over_direct_p50": ("node", "direct", "p50"),
    # What the node API adds to the hop: the ratios move with the day's hop cost (this VM's
    # wake-ups are slower when it is otherwise idle), this much less.
    "node_p50_minus_proxy_p50_us": ("node", "proxy", "p50"),
    "node_tput_over_proxy_tput": ("node", "proxy", "tput"),
    "node_tput_over_proxy2_tput": ("node", "proxy2", "tput"),
    **{f"{c}_{f}_over_node_{f}": (c, "node", f) for c in ("node_tcp", "node_curve") for f in ("p50", "tput")},
    # The interleaved run: its cases paired message by message.
    "interleaved_node_p50_over_proxy_p50": ("node_interleaved", "proxy_interleaved", "p50"),
    "interleaved_node_p50_over_direct_p50": ("node_interleaved", "direct_interleaved", "p50"),
    "interleaved_node_p50_minus_proxy_p50_us": ("node_interleaved", "proxy_interleaved", "p50"),
    # That difference in two: the hub's hop against the raw proxy's, both with raw pyzmq ends,
    # and the node API's own cost through the hub.
    "interleaved_hub_p50_minus_proxy_p50_us": ("hub_interleaved", "proxy_interleaved", "p50"),
    "interleaved_node_p50_minus_hub_p50_us": ("node_interleaved", "hub_interleaved", "p50"),
}


def summarise(lat: dict, tput: dict, received: dict, hz: list, n: int) -> dict:
    """The results from each case's per-repeat figures: `lat[case]` a list of {"p50", "p99",
    "count"} (µs), `tput[case]` a list of msg/s, `received[case]` a list of counts, `hz` the
    `topic hz` cases. The `PAIRED` figures are taken repeat by repeat, then summarised as
    median, min and max."""
    series = {(c, f): [x[f] for x in v] for c, v in lat.items() for f in ("p50", "p99")}
    series |= {(c, "tput"): v for c, v in tput.items()}

    def paired(a: str, b: str, figure: str, minus: bool) -> dict | None:
        op = operator.sub if minus else operator.truediv
        return spread(map(op, series[a, figure], series[b, figure]))

    return {
        "suite": "graph",
        "runs": len(lat["node"]),
        "messages_per_run": n,
        "latency_us": {c: {f: spread(series[c, f]) for f in ("p50", "p99")} for c in lat},
        "throughput_msg_per_s_400KB": {c: spread(v) for c, v in tput.items()},
        "throughput_received": received,
        "ratios": {name: paired(*cases, name.endswith("_us")) for name, cases in PAIRED.items()},
        "topic_hz": hz,
        "targets": TARGETS,
    }


def misses(r: dict) -> list[str]:
    """The targets missed (`TARGETS`), each said with its figure: medians over repeats."""
    t, ra = r["targets"], r["ratios"]
    figures = {  # the target's key: (what, the figure's spread over repeats)
        "node_p50_over_proxy_p50": ("node API 1 KB p50 over raw proxy", ra["node_p50_over_proxy_p50"]),
        "node_p50_over_direct_p50": ("node API 1 KB p50 over raw direct", ra["node_p50_over_direct_p50"]),
        "node_p99_us": ("node API 1 KB p99", r["latency_us"]["node"]["p99"]),
        "node_tput_over_proxy_tput": ("node API 400 KB msg/s over raw proxy", ra["node_tput_over_proxy_tput"]),
    }
    out = []
    for key, (what, s) in figures.items():
        value, at_least = None if s is None else s["median"], key == "node_tput_over_proxy_tput"
        if value is None or (value < t[key] if at_least else value > t[key]):
            shown = "none measured" if value is None else _shown(value, key)
            out.append(f"{what} {shown} {'<' if at_least else '>'} {_shown(t[key], key)}")
    return out + [
        f"topic hz at {h['target_hz']:g} Hz: error {100 * h['error']:.3f} % > {100 * t['topic_hz_error']:g} %"
        for h in r["topic_hz"]
        if h["error"] > t["topic_hz_error"]
    ]


def _shown(value: float, key: str) -> str:
    """A figure or target with its unit: 456 µs where the key ends in _us, else ×1.23 (a ratio)."""
    return f"{value:.0f} µs" if key.endswith("_us") else f"×{value:.3g}"


def table(r: dict) -> str:
    lat, tp, ra = r["latency_us"], r["throughput_msg_per_s_400KB"], r["ratios"]

    def f(s: dict) -> str:
        return median_range(s, 0)

    def cells(figure: str, suffix: str = "") -> str:
        return " | ".join(f(lat[c + suffix][figure]) for c in ("direct", "proxy", "node"))

    def x(name: str, spread_too: bool = False) -> str:
        s = ra[name]
        return f"×{s['median']:.2f}" + (f" ({s['min']:.2f}–{s['max']:.2f})" if spread_too else "")

    def of(prefix: str) -> str:
        return f"{x(prefix + 'node_p50_over_proxy_p50')} of proxy, {x(prefix + 'node_p50_over_direct_p50')} of direct"

    rows = [
        "| measure | raw direct | raw proxy | node API via hub | ratio (median, min–max) | target |",
        "|---|---|---|---|---|---|",
        f"| 1 KB latency p50 (µs) | {cells('p50')} | {of('')} | ≤ ×1.5, ≤ ×2 |",
        f"| 1 KB latency p50, node API minus raw proxy (µs, paired) | | | {f(ra['node_p50_minus_proxy_p50_us'])} | | |",
        f"| 1 KB latency p99 (µs) | {cells('p99')} | | ≤ 2000 µs |",
        f"| the cases at once, interleaved: 1 KB p50 (µs) | {cells('p50', '_interleaved')} | {of('interleaved_')}; "
        f"node API minus raw proxy {f(ra['interleaved_node_p50_minus_proxy_p50_us'])} µs | |",
        "| the same run, through the hub with raw pyzmq ends: 1 KB p50 (µs) | | "
        f"{f(lat['hub_interleaved']['p50'])} | | "
        f"the hub minus raw proxy {f(ra['interleaved_hub_p50_minus_proxy_p50_us'])} µs, node API minus this "
        f"{f(ra['interleaved_node_p50_minus_hub_p50_us'])} µs | |",
        f"| 400 KB throughput (msg/s) | | {f(tp['proxy'])} | {f(tp['node'])} | "
        f"{x('node_tput_over_proxy_tput', True)} | ≥ ×0.6 |",
        f"| the same, raw proxy with two I/O threads as the hub (msg/s) | | {f(tp['proxy2'])} | {f(tp['node'])} | "
        f"{x('node_tput_over_proxy2_tput', True)} | |",
    ]
    for c, name in (("node_tcp", "tcp loopback"), ("node_curve", "tcp loopback with CURVE")):
        rows.append(
            f"| node API over {name}: 1 KB p50 (µs) / 400 KB msg/s | | | {f(lat[c]['p50'])} / {f(tp[c])} | "
            f"{x(c + '_p50_over_node_p50')} / {x(c + '_tput_over_node_tput')} of the node API over ipc | |"
        )
    for h in r["topic_hz"]:
        rows.append(
            f"| `topic hz` at {h['target_hz']:.0f} Hz | publisher {h['publisher_hz']:.2f} Hz | | "
            f"topic hz {h['topic_hz']:.2f} Hz | error {100 * h['error']:.3f} % | ≤ 1 % |"
        )
    return "\n".join(rows)
