"""`liquidlab bench record`: recorder throughput, playback timing and `info` on a 1 GB file.

- throughput: a paced stream of mixed messages (poses, container states, particles, colour
  grids) through a real hub with the in-hub recorder, at several MB/s; the file is checked for
  every message (count and sequence gaps). Baseline: `RecordingWriter` alone, from memory.
- playback: `liquidlab play` of irregularly timed messages (and once more with colour grids
  among them, so that chunks are decompressed while playing), send lateness, arrival times at a
  subscriber against the recorded times, and the player's CPU use, over several trials.
  Baseline: a sender pacing the same schedule with `time.sleep`, from messages read beforehand.
- info: the summary of a 1 GB recording (generated once in out_dir with the writer; random,
  incompressible array data so the file really is 1 GB). Baseline: the stock `mcap` reader's
  `get_summary()`.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np

from liquidlab.messages import ContainerState, ContainerStates, Particles, Pose, SurfaceColour, codec
from liquidlab.tools.bench import case, describe, median_range, spread, wait_until, write
from liquidlab.tools.recording import Recording, RecordingWriter

MB = 1e6
# The targets: mixed messages recorded with none lost up to this rate (MB/s, at least), the
# player's send lateness p99 (ms, at most), `info` on a 1 GB recording as a process (s, below).
TARGETS = {"record_mb_s": 50.0, "send_p99_ms": 2.0, "info_s": 1.0}
_HUB = "import sys; from liquidlab.tools.recording.inhub import main; sys.exit(main(sys.argv[1]))"
_VERB = (
    "import argparse, importlib, sys; m = importlib.import_module('liquidlab.tools.verbs.' + sys.argv[1]); "
    "p = argparse.ArgumentParser(); m.add_arguments(p); sys.exit(m.main(p.parse_args(sys.argv[2:])))"
)


def _stats(x) -> dict:
    return describe(x, "p50", "p99", "max")


def _hub(args: list[str], env: dict) -> subprocess.Popen:
    """A hub process (`args` after the interpreter's) in its own session, its output dropped."""
    return subprocess.Popen(
        [sys.executable, *args], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )


# -- the mixed stream --------------------------------------------------------------------------


def mixed_rounds(rng: np.random.Generator, variants: int = 64) -> list[list[tuple[str, list]]]:
    """Rounds of the stream (about 230 KB each): 20 poses, 5 container states, particles, a colour grid.

    Particles are random and differ between the `variants` rounds (incompressible; the rounds
    repeat 15 MB apart, beyond zstd's window); the colour grid is smooth (compressible).
    """
    return [mixed_round(rng) for _ in range(variants)]


def mixed_round(rng: np.random.Generator) -> list[tuple[str, list]]:
    """One round of the stream (see `mixed_rounds`): (topic, encoded frames) of each message."""
    pose = Pose(target="cup", position=np.array([0.1, 0.3, 0.0]), orientation=np.array([1.0, 0, 0, 0]))
    state = ContainerState(
        name="tank",
        base=np.zeros(3),
        centre=np.zeros(3),
        orientation=np.array([1.0, 0, 0, 0]),
        tilt=np.zeros(3),
        volume=1e-3,
        level=0.01,
        level_y=0.05,
        max_volume=2e-3,
        outflow_point=np.zeros(3),
        displaced_volume=0.0,
        dipped_in=None,
    )
    particles = Particles(
        positions=rng.random((2000, 3), dtype=np.float32), colours=rng.random((2000, 4), dtype=np.float32)
    )
    yy, xx = np.mgrid[0:100, 0:100] / 100.0
    rgba = np.stack([xx, yy, xx * yy, np.ones_like(xx)], axis=-1).astype(np.float32)
    surface = SurfaceColour(origin=np.zeros(3), spacing=0.003, rgba=rgba, mask=np.ones((100, 100), dtype=bool))
    msgs = (
        [("/input/pose", pose)] * 20
        + [("/liquid/containers", ContainerStates(containers=[state] * 2))] * 5
        + [("/liquid/particles", particles), ("/colour/surface/tank", surface)]
    )
    return [(topic, codec.encode(topic, m, "bench:0:x", 0, 0)) for topic, m in msgs]


def _nbytes(frames: list) -> int:
    return sum(memoryview(f).nbytes for f in frames)


def _numbered(streams: list, publisher: str):
    """Each round of `streams` in turn, forever: its messages with their own topic's next sequence
    number, `publisher` and the publish time in their envelopes."""
    seqs: dict[str, int] = {}
    for k in itertools.count():
        round_ = []
        for topic, frames in streams[k % len(streams)]:
            seqs[topic] = seqs.get(topic, 0) + 1
            round_.append(_with_seq(frames, seqs[topic], publisher))
        yield round_


def _with_seq(frames: list, seq: int, publisher: str) -> list:
    import msgpack

    env = msgpack.unpackb(frames[1])
    env[2], env[3], env[4] = publisher, seq, time.time_ns()
    return [frames[0], msgpack.packb(env), *frames[2:]]


def bench_writer(out_dir: Path, rounds: int) -> dict:
    """Baseline: RecordingWriter.add from memory, MB/s (zstd, flushed every 0.25 s of work)."""
    streams = mixed_rounds(np.random.default_rng(1))
    size = sum(_nbytes(fr) for _, fr in streams[0])
    path = out_dir / "writer-only.mcap"
    w = RecordingWriter(path)
    t = time.perf_counter()
    next_flush = t + 0.25
    for messages in itertools.islice(_numbered(streams, "w:0:x"), rounds):
        for frames in messages:
            w.add(frames, time.time_ns())
        if time.perf_counter() > next_flush:
            w.flush()
            next_flush += 0.25
    w.close()
    elapsed = time.perf_counter() - t
    path.unlink()
    return {"mb_per_s": rounds * size / MB / elapsed, "messages_per_s": rounds * len(streams[0]) / elapsed}


def bench_throughput(out_dir: Path, target_mb_s: float, duration_s: float) -> dict:
    """The paced stream through a hub recording itself; what reached the file."""
    import zmq

    from liquidlab.nodes.runtime import graph

    name = f"bench{uuid.uuid4().hex[:8]}"
    path = out_dir / f"throughput-{int(target_mb_s)}.mcap"
    env = {**os.environ, "LIQUIDLAB_GRAPH": name}
    hub = _hub(["-c", _HUB, str(path)], env)
    try:
        wait_until(lambda: graph.hub_running(name), 10, "the hub did not start")
        sock: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.PUB)
        sock.setsockopt(zmq.SNDHWM, 100_000)
        graph.connect(sock, graph.endpoints(name).publish)
        time.sleep(0.5)  # the hub's XSUB subscription reaches this PUB
        sent, nbytes, late = _send_paced(sock, mixed_rounds(np.random.default_rng(2)), target_mb_s, duration_s)
        catch_up = _settled(path)
        sock.close(linger=2000)
    finally:
        hub.send_signal(signal.SIGTERM)
        hub.wait(30)
    with Recording(path) as rec:
        recorded, gaps = rec.message_count, rec.drops["total"]
    size = path.stat().st_size
    path.unlink()
    return {
        "target_mb_s": target_mb_s,
        "offered_mb_s": nbytes / MB / duration_s,
        "sent": sent,
        "recorded": recorded,
        "lost": sent - recorded,
        "gaps": gaps,
        "file_mb": size / MB,
        "sender_behind_s": late,
        "recorder_catch_up_s": catch_up,
    }


def _settled(path: Path, timeout_s: float = 60.0) -> float:
    """Seconds until the file stops growing for 0.6 s (flushes come every 0.25 s): the recorder's lag."""
    start = time.monotonic()
    size, still_since = -1, start
    while time.monotonic() - start < timeout_s:
        now_size = path.stat().st_size if path.exists() else 0
        if now_size != size:
            size, still_since = now_size, time.monotonic()
        elif time.monotonic() - still_since > 0.6:
            return still_since - start
        time.sleep(0.05)
    return timeout_s


def _send_paced(sock, streams, target_mb_s: float, duration_s: float) -> tuple[int, int, float]:
    size = sum(_nbytes(fr) for _, fr in streams[0])
    period = size / (target_mb_s * MB)
    rounds = _numbered(streams, "bench:1:y")
    start = time.perf_counter()
    sent = nbytes = 0
    k = 0
    while (now := time.perf_counter()) - start < duration_s:
        due = start + k * period
        if due > now:
            time.sleep(due - now)
        for frames in next(rounds):
            sock.send_multipart(frames, copy=False)
        sent += len(streams[0])
        nbytes += size
        k += 1
    return sent, nbytes, max(0.0, time.perf_counter() - (start + k * period))


# -- playback timing ---------------------------------------------------------------------------


def _timing_file(path: Path, n: int, grids_every: int = 0) -> np.ndarray:
    """n poses at irregular intervals (exponential, mean 2 ms); returns their log times (ns).

    With `grids_every`, a colour grid (160 KB, compressible, as the colour node sends) follows
    every that many poses, halfway to the next one: the file then has a 4 MiB chunk to
    decompress every ~0.6 s of playing, as a real recording does.
    """
    rng = np.random.default_rng(3)
    times = 1_700_000_000_000_000_000 + np.cumsum(rng.exponential(2e6, n).astype(np.int64) + 200_000)
    pose = Pose(target="cup", position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0]))
    grid = mixed_round(rng)[-1][1]
    w = RecordingWriter(path)
    for i, t in enumerate(times):
        w.add(codec.encode("/input/pose", pose, "t:0:z", i + 1, int(t)), int(t))
        if grids_every and i % grids_every == 0 and i + 1 < n:
            w.add(_with_seq(grid, i // grids_every + 1, "t:0:g"), int(t + times[i + 1]) // 2)
    w.close()
    return times


def naive_sender(path: str, graph_name: str) -> None:
    """Baseline player: every message read first, then `time.sleep` until each one's time; prints
    its lateness (ms) and CPU use."""
    import zmq

    from liquidlab.nodes.runtime import graph

    sock: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.PUB)
    graph.connect(sock, graph.endpoints(graph_name).publish)
    time.sleep(0.5)
    with Recording(path) as rec:
        msgs = list(rec.messages())
    cpu, start, t0 = time.process_time(), time.perf_counter(), msgs[0].log_time
    late = []
    for m in msgs:
        due = start + (m.log_time - t0) / 1e9
        wait = due - time.perf_counter()  # once: read twice, the second could be negative
        if wait > 0:
            time.sleep(wait)
        sock.send_multipart(m.frames)
        late.append((time.perf_counter() - due) * 1e3)
    _report(late, time.process_time() - cpu, time.perf_counter() - start)
    sock.close(linger=2000)


def player(path: str, graph_name: str) -> None:
    """The real Player (what `liquidlab play` runs); prints its send lateness (ms) and CPU use."""
    from liquidlab.tools.recording.player import Player, PlayNode

    node = PlayNode(name="play_bench", graph_name=graph_name, auto_hub=False)
    with Recording(path) as rec:
        p = Player(rec, node)
        cpu, start = time.process_time(), time.perf_counter()
        p.run()
        cpu, wall = time.process_time() - cpu, time.perf_counter() - start
        p.close()
    node.close()
    _report([ns / 1e6 for ns in p.lateness_ns], cpu, wall)


def _report(late_ms: list[float], cpu_s: float, wall_s: float) -> None:
    print(json.dumps({"late_ms": late_ms, "cpu_s": cpu_s, "wall_s": wall_s}))


PLAYERS = {"baseline_sleep": "naive_sender", "play": "player"}  # label -> the function here that plays
_PLAYER = "import sys; from liquidlab.tools.bench.record import {0}; {0}(sys.argv[1], sys.argv[2])"


def bench_playback(out_dir: Path, n: int, repeats: int, grids_every: int = 0) -> dict:
    """Send lateness inside each player, and arrival error at a subscriber (both in ms).

    The players take turns, `repeats` times each, so that all meet the same machine; the
    machine's own stalls (`machine_stalls`) set a floor no player can beat.
    """
    import zmq

    from liquidlab.nodes.runtime import graph

    name = f"bench{uuid.uuid4().hex[:8]}"
    path = out_dir / "timing.mcap"
    times = _timing_file(path, n, grids_every)
    env = {**os.environ, "LIQUIDLAB_GRAPH": name}
    hub = _hub(["-m", "liquidlab.tools.cli", "run", "hub"], env)
    results: dict = {
        "loadavg_before": os.getloadavg()[0],
        "messages": n,
        "grids_every": grids_every,
        "machine_stalls": machine_stalls(1.0),
    }
    trials: dict[str, list] = {label: [] for label in PLAYERS}
    try:
        wait_until(lambda: graph.hub_running(name), 10, "the hub did not start")
        sub: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.SUB)
        sub.setsockopt(zmq.SUBSCRIBE, b"/input/pose\0")
        graph.connect(sub, graph.endpoints(name).subscribe)
        time.sleep(0.3)
        for _ in range(repeats):
            for label, function in PLAYERS.items():
                trials[label].append(_trial(function, path, env, sub, times))
        sub.close(linger=0)
    finally:
        hub.send_signal(signal.SIGTERM)
        hub.wait(10)
        path.unlink()
    return {**results, **{label: _over_trials(t) for label, t in trials.items()}}


def _trial(function: str, path: Path, env: dict, sub, times: np.ndarray) -> dict:
    """One play of the file by the player `function` of this module: its lateness, CPU, and the arrivals at `sub`."""
    from .lab import machine_jiffies

    busy0, total0 = machine_jiffies()
    proc = subprocess.Popen(
        [sys.executable, "-c", _PLAYER.format(function), str(path), env["LIQUIDLAB_GRAPH"]],
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    arrivals = _arrivals(sub, len(times), timeout_s=30 + len(times) * 0.003)
    stdout, stderr = proc.communicate(timeout=30)
    if proc.returncode:
        raise RuntimeError(f"bench: a player exited {proc.returncode}: {stderr[-2000:]}")
    busy1, total1 = machine_jiffies()
    report = json.loads(stdout)
    entry = {
        "send_lateness_ms": _stats(np.abs(report["late_ms"])),
        "cpu_pct": 100 * report["cpu_s"] / report["wall_s"],
        "machine_busy_cores": (busy1 - busy0) / max(1, total1 - total0) * (os.cpu_count() or 1),
        "received": len(arrivals),
    }
    if len(arrivals) == len(times):
        error_ms = ((arrivals - arrivals[0]) - (times - times[0]) / 1e9) * 1e3
        entry["arrival_error_ms"] = _stats(np.abs(error_ms - np.median(error_ms)))
    return entry


def _over_trials(trials: list[dict]) -> dict:
    """Each trial, and the median / min / max over trials of its main figures."""

    def over(group: str, key: str):
        return spread(t[group][key] if group in t else None for t in trials)

    return {
        "trials": trials,
        "send_p50_ms": over("send_lateness_ms", "p50"),
        "send_p99_ms": over("send_lateness_ms", "p99"),
        "send_max_ms": over("send_lateness_ms", "max"),
        "arrival_p99_ms": over("arrival_error_ms", "p99"),
        "cpu_pct": spread(t["cpu_pct"] for t in trials),
    }


def machine_stalls(seconds: float) -> dict:
    """How long a busy loop here goes without the CPU (gaps over 1 ms): the VM's or the host's doing."""
    gaps = []
    end = last = time.perf_counter()
    end += seconds
    while (now := time.perf_counter()) < end:
        if now - last > 1e-3:
            gaps.append(now - last)
        last = now
    return {"stalled_pct": 100 * sum(gaps) / seconds, "count": len(gaps), "max_ms": 1e3 * max(gaps, default=0.0)}


def _arrivals(sub, n: int, timeout_s: float) -> np.ndarray:
    out: list[float] = []
    end = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < end:
        if sub.poll(100):
            sub.recv_multipart()
            out.append(time.perf_counter())
    return np.array(out)


# -- info on a big file ------------------------------------------------------------------------


def big_file(out_dir: Path, size_gb: float = 1.0) -> Path:
    """A size_gb recording, written once (reused if present): 1 MB random arrays and small poses."""
    path = out_dir / f"big-{size_gb:g}GB.mcap"
    if path.exists() and path.stat().st_size >= size_gb * 1e9 * 0.95:
        return path
    rng = np.random.default_rng(4)
    blocks = [rng.random((512, 512), dtype=np.float32) for _ in range(16)]  # 1 MiB each, incompressible
    pose = Pose(target="cup", position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0]))
    w = RecordingWriter(path.with_suffix(".part"))
    t, i = 1_700_000_000_000_000_000, 0
    while w.size < size_gb * 1e9:
        i += 1
        surface = SurfaceColour(
            origin=np.zeros(3),
            spacing=0.003,
            rgba=blocks[i % 16].reshape(256, 256, 4),
            mask=np.ones((256, 256), dtype=bool),
        )
        w.add(codec.encode("/colour/surface/tank", surface, "b:0:a", i, t), t)
        for j in range(20):
            t += 500_000
            w.add(codec.encode("/input/pose", pose, "b:0:b", i * 20 + j, t), t)
    w.close()
    path.with_suffix(".part").rename(path)
    return path


def bench_info(out_dir: Path, repeats: int) -> dict:
    from mcap.reader import make_reader

    from liquidlab.tools.recording.summary import summarize

    path = big_file(out_dir)
    api, cli, stock = [], [], []
    for _ in range(repeats):
        t = time.perf_counter()
        with Recording(path) as rec:
            info = summarize(rec)
        api.append(time.perf_counter() - t)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", _VERB, "info", str(path), "--json"], check=True, capture_output=True)
        cli.append(time.perf_counter() - t)
        t = time.perf_counter()
        with open(path, "rb") as f:
            make_reader(f).get_summary()
        stock.append(time.perf_counter() - t)
    return {
        "file_gb": path.stat().st_size / 1e9,
        "messages": info["messages"],
        "api_s": _stats(api),
        "cli_s": _stats(cli),
        "baseline_stock_get_summary_s": _stats(stock),
        "api_over_stock": float(np.median(api) / np.median(stock)),
    }


def run(out_dir: Path, quick: bool = False) -> dict:
    """All three measurements; writes record.json into out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)  # the measurements' files go there first
    duration = 3.0 if quick else 10.0
    results = {
        "writer_only": case("writer alone", bench_writer, out_dir, 100 if quick else 500),
        "throughput": [
            case(f"recording {mb} MB/s", bench_throughput, out_dir, mb, duration)
            for mb in ((50,) if quick else (25, 50, 75, 100))
        ],
        "playback": case("playback", bench_playback, out_dir, 1000 if quick else 3000, 3 if quick else 5),
        "playback_chunked": case(
            "playback, grids every 10th",
            bench_playback,
            out_dir,
            1000 if quick else 3000,
            2 if quick else 3,
            grids_every=10,
        ),
        "info": case("info", bench_info, out_dir, 3 if quick else 7),
        "quick": quick,
        "targets": TARGETS,
    }
    return write(out_dir, "record", results)


def misses(results: dict) -> list[str]:
    """The targets missed (``TARGETS``), each said with its figure: the real player's lateness as
    the median over trials, `info` as a process, its median over repeats."""
    t, out = results["targets"], []
    if (kept := recorded_without_loss(results["throughput"])) < t["record_mb_s"]:
        out.append(f"recording mixed messages: none lost up to {kept:.1f} MB/s < {t['record_mb_s']:g} MB/s")
    for key in ("playback", "playback_chunked"):
        if (p99 := results[key]["play"]["send_p99_ms"]["median"]) > t["send_p99_ms"]:
            out.append(f"{key}: send lateness p99 {p99:.2f} ms > {t['send_p99_ms']:g} ms")
    if (info := results["info"]["cli_s"]["p50"]) >= t["info_s"]:
        out.append(f"info on a {results['info']['file_gb']:.2f} GB file as a process {info:.2f} s ≥ {t['info_s']:g} s")
    return out


def recorded_without_loss(throughput: list[dict]) -> float:
    """The highest rate offered (MB/s) up to which every run reached the file whole (0 if none did)."""
    kept = 0.0
    for r in sorted(throughput, key=lambda r: r["offered_mb_s"]):
        if r["lost"] or r["gaps"]:
            break
        kept = r["offered_mb_s"]
    return kept


def table(results: dict) -> str:
    """The results as Markdown."""
    w = results["writer_only"]
    lines = [
        "| recording: target MB/s | offered MB/s | sent | recorded | lost | gaps | recorder lag after (s) "
        "| file MB | target / writer-only |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["throughput"]:
        lines.append(
            f"| {r['target_mb_s']:.0f} | {r['offered_mb_s']:.1f} | {r['sent']} | {r['recorded']} | "
            f"{r['lost']} | {r['gaps']} | {r['recorder_catch_up_s']:.2f} | {r['file_mb']:.0f} | "
            f"{r['target_mb_s'] / w['mb_per_s']:.2f} |"
        )
    lines += [f"| baseline: writer only, from memory | {w['mb_per_s']:.0f} | | | | | | | 1 |"]
    for key in ("playback", "playback_chunked"):
        lines += ["", *_playback_table(key, results[key])]
    i = results["info"]
    lines += [
        "",
        f"| info on a {i['file_gb']:.2f} GB file ({i['messages']} messages) | median s | max s |",
        "|---|---|---|",
        f"| Recording() + summarize (API) | {i['api_s']['p50']:.3f} | {i['api_s']['max']:.3f} |",
        f"| `info --json` process (Python start included) | {i['cli_s']['p50']:.3f} | {i['cli_s']['max']:.3f} |",
        f"| baseline: stock mcap get_summary() | {i['baseline_stock_get_summary_s']['p50']:.3f} | "
        f"{i['baseline_stock_get_summary_s']['max']:.3f} |",
    ]
    return "\n".join(lines)


def _playback_table(key: str, r: dict) -> list[str]:
    """One playback scenario: medians over trials, with min-max where the spread matters."""

    m = r["machine_stalls"]
    what = f"{r['messages']} poses" + (f", a colour grid every {r['grids_every']}" if r["grids_every"] else "")
    lines = [
        f"| {key}: {what}; load {r['loadavg_before']:.1f}; the machine stalled a busy loop {m['stalled_pct']:.1f}% "
        f"of 1 s (max {m['max_ms']:.1f} ms) | trials | send lateness p50 | p99 (min-max) | max | "
        "arrival error p99 (min-max) | player CPU % |",
        "|---|---|---|---|---|---|---|",
    ]
    for label in (k for k in r if isinstance(r[k], dict) and "trials" in r[k]):
        x = r[label]
        lines.append(
            f"| {label} | {len(x['trials'])} | {x['send_p50_ms']['median']:.3f} | "
            f"{median_range(x['send_p99_ms'], 2)} | {x['send_max_ms']['median']:.1f} | "
            f"{median_range(x['arrival_p99_ms'], 2)} | {x['cpu_pct']['median']:.0f} |"
        )
    return lines
