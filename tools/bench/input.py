"""`liquidlab bench input`: the tracker driver's latency and CPU use against the emulator.

The emulator runs in its own process on a pty; this process runs the real driver
(``TrackerPort`` over pyserial, then ``Calibration``) as a node would: ``poll`` in a loop.

- latency: from the emulator writing a record (all bytes at once; CLOCK_MONOTONIC, shared by all
  processes) to the parsed ``Sample`` and calibrated pose being ready here; also the driver's
  own share, from the read returning to the pose. The pty has no line delay, so this is what
  the driver adds (wake-up, read, parse, calibrate), not the RS-232 transfer time.
- CPU: ``time.process_time`` of this process over windows of 0.5 s while keeping up, at the
  device rate (60 Hz) and at the line rate of 115200 baud (records back to back).
- baseline, in the same run: a bare pyserial reader of the same stream (select + read, no
  parsing); the ratios say what parsing and calibration cost on top of reading.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from liquidlab.tools.bench import case, describe, median_range, spread, wait_until, write

LINE_RATE_HZ = 10_000.0  # asks for more than 115200 baud can carry: the line sets the pace
DEVICE_RATE_HZ = 60.0  # the tracker's own update rate, where the targets hold
# The driver's targets at the device rate: last byte → pose latency p50 (µs, at most) and its
# CPU (% of a core, below).
TARGETS = {"latency_p50_us": 1000.0, "cpu_percent": 5.0}


def _emulate(link: str, rate: float, seconds: float, out: str, path: str = "sweep") -> None:
    """Child process: an emulator at ``link`` for ``seconds`` moving along ``path``; writes its
    records to ``out``."""
    from liquidlab.nodes.tracker.device import DeviceConfig
    from liquidlab.nodes.tracker.emulator import Emulator

    em = Emulator(path, DeviceConfig(update_hz=rate, reset_busy_s=0.1), link=link).start()
    time.sleep(seconds)
    em.stop()
    Path(out).write_text(json.dumps([[r.t_ns, *r.truth.position_cm.tolist()] for r in em.sent]))


def _with_emulator(rate: float, seconds: float, read):
    """Run ``read(link, seconds)`` against an emulator process; returns (its result, sent)."""
    tmp = Path(tempfile.mkdtemp(prefix="liquidlab-bench-input-"))
    link, out = tmp / "tty", tmp / "sent.json"
    code = (
        f"from liquidlab.tools.bench.input import _emulate; "
        f"_emulate({str(link)!r}, {rate!r}, {seconds + 0.6!r}, {str(out)!r})"
    )
    child = subprocess.Popen([sys.executable, "-c", code])
    try:
        wait_until(link.exists, 10, "the emulator made no pty")
        result = read(str(link), seconds)
        child.wait(timeout=30)
        sent = json.loads(out.read_text())
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=5)
        for f in (out, link):
            f.unlink(missing_ok=True)
        tmp.rmdir()
    return result, sent


def _cpu_windows(marks: list[tuple[float, float]]) -> list[float]:
    """CPU % per 0.5 s window from (wall, cpu) marks."""
    out, (w0, c0) = [], marks[0]
    for w, c in marks[1:]:
        if w - w0 >= 0.5:
            out.append(100.0 * (c - c0) / (w - w0))
            w0, c0 = w, c
    return out


def _driver(binary: bool):
    def read(link: str, seconds: float) -> dict:
        from liquidlab.nodes.tracker.calibration import Calibration
        from liquidlab.nodes.tracker.port import PortConfig, TrackerPort

        port, cal = TrackerPort(PortConfig(link, binary=binary)), Calibration()
        give_up = time.monotonic() + 5.0
        while port.status != "ok" and time.monotonic() < give_up:
            port.poll(0.05)  # connecting; nothing is streamed before the driver's own "C"
        rows, marks = [], []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for s in port.poll(0.05):
                pose = cal.pose(s.position_cm, s.euler_deg)
                rows.append((s.t_ns, time.monotonic_ns(), *s.position_cm))
                assert pose is not None
            marks.append((time.monotonic(), time.process_time()))
        port.close()
        return {"rows": rows, "marks": marks, "status": port.status}

    return read


def _raw(link: str, seconds: float) -> dict:
    """Baseline: pyserial with select and read, counting bytes into records, no parsing."""
    import select

    import serial

    n = 47
    rows: list[tuple[int, int]] = []
    marks, got = [], 0
    with serial.Serial(link, 115200, timeout=0) as port:
        port.write(b"uO2,4,1\rC")
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if select.select([port.fileno()], [], [], 0.05)[0]:
                got += len(port.read(max(1, port.in_waiting)))
                t = time.monotonic_ns()
                rows += [(t, t)] * (got // n - len(rows))
            marks.append((time.monotonic(), time.process_time()))
    return {"rows": rows, "marks": marks, "status": "ok"}


def _case(name: str, rate: float, seconds: float) -> dict:
    """One round of one case: latency percentiles, CPU per 0.5 s window, order check."""
    read = _raw if name == "raw" else _driver(name == "binary")
    result, sent = _with_emulator(rate, seconds, read)
    rows = result["rows"]
    k = len(rows)
    writes = np.array([r[0] for r in sent[:k]], dtype=np.int64)
    arrived = np.array([r[0] for r in rows], dtype=np.int64)
    ready = np.array([r[1] for r in rows], dtype=np.int64)
    mismatched = 0
    if name != "raw":  # the samples must be the records sent, in order
        tol = 0.006 if name == "ascii" else 0.003
        mismatched = int(sum(np.max(np.abs(np.array(r[2:]) - s[1:])) > tol for r, s in zip(rows, sent)))
    cpu = _cpu_windows(result["marks"])
    wall = result["marks"][-1][0] - result["marks"][0][0]
    rate_done = k / wall
    return {
        "records_per_s": rate_done,
        "mismatched": mismatched,
        "latency_us": describe((ready - writes) / 1e3, "p50", "p99", "max"),
        "driver_share_us": describe((ready - arrived) / 1e3, "p50", "p99", "max"),
        "cpu_percent": cpu,
        # CPU time per record, so cases that ran at different record rates compare.
        "cpu_us_per_record": [c * 1e4 / rate_done for c in cpu],
    }


def _combine(name: str, rate: float, rounds: list[dict]) -> dict:
    """Medians and spread over rounds (CPU: over every 0.5 s window of every round)."""
    return {
        "case": name,
        "rate_hz_asked": rate,
        "rounds": len(rounds),
        "records_per_s": spread([r["records_per_s"] for r in rounds]),
        "mismatched": sum(r["mismatched"] for r in rounds),
        "latency_us": {q: spread([r["latency_us"][q] for r in rounds]) for q in ("p50", "p99")},
        "driver_share_us": {"p50": spread([r["driver_share_us"]["p50"] for r in rounds])},
        "cpu_percent": spread([c for r in rounds for c in r["cpu_percent"]]),
        "cpu_us_per_record": spread([c for r in rounds for c in r["cpu_us_per_record"]]),
    }


def _compute_case(n: int = 2000, repeats: int = 5) -> dict:
    """Parse and calibrate back to back, no I/O: the driver's work per record when warm."""
    from liquidlab.nodes.tracker.calibration import Calibration
    from liquidlab.nodes.tracker.device import IsotrakDevice
    from liquidlab.nodes.tracker.motion import Sweep
    from liquidlab.nodes.tracker.protocol import Parser
    from liquidlab.nodes.tracker.records import Layout

    out = {}
    for name, layout in (("ascii", Layout((2, 4, 1))), ("binary", Layout((2, 4, 11), True))):
        device = IsotrakDevice(Sweep())
        device.settings.items, device.settings.binary = layout.items, layout.binary
        wires = [device.record(1, 0.01 * k)[0] for k in range(n)]
        per_record = []
        for _ in range(repeats):
            parser, cal = Parser(layout), Calibration()
            t0 = time.perf_counter()
            for wire in wires:
                for s in parser.feed(wire):
                    cal.pose(s.position_cm, s.euler_deg)
            per_record.append((time.perf_counter() - t0) / n * 1e6)
        out[name] = spread(per_record)
    return out


def run(out_dir: Path, quick: bool = False) -> dict:
    """Measure every case, interleaved over rounds so that machine noise hits all alike.

    Quick: one round of 1.2 s per case (about 17 s); else three rounds of 3 s. Writes
    ``input.json`` into out_dir and returns the results.
    """
    seconds, n_rounds = (1.2, 1) if quick else (3.0, 3)
    plan = [(name, rate) for rate in (DEVICE_RATE_HZ, LINE_RATE_HZ) for name in ("raw", "ascii", "binary")]
    rounds = [
        {key: case(f"{key[0]} at {key[1]:g} Hz, round {i + 1}/{n_rounds}", _case, *key, seconds) for key in plan}
        for i in range(n_rounds)
    ]
    cases = [_combine(*key, [r[key] for r in rounds]) for key in plan]
    ratios = {}
    for rate, label in ((DEVICE_RATE_HZ, "60hz"), (LINE_RATE_HZ, "line")):
        for fmt in ("ascii", "binary"):
            pairs = [(r[(fmt, rate)], r[("raw", rate)]) for r in rounds]
            ratios[f"{fmt}_{label}_latency_p50_over_raw"] = spread(
                [_ratio(c["latency_us"]["p50"], b["latency_us"]["p50"]) for c, b in pairs]
            )
            ratios[f"{fmt}_{label}_cpu_per_record_over_raw"] = spread(
                [_ratio(np.median(c["cpu_us_per_record"]), np.median(b["cpu_us_per_record"])) for c, b in pairs]
            )
    return write(
        out_dir,
        "input",
        {
            "suite": "input",
            "quick": quick,
            "seconds_per_case": seconds,
            "rounds": n_rounds,
            "cases": cases,
            "warm_compute_us_per_record": _compute_case(),
            "ratios": ratios,
            "targets": TARGETS,
        },
    )


def misses(results: dict) -> list[str]:
    """The targets missed by the driver at the device rate (``TARGETS``), each said with its
    figure: medians over rounds (latency) and over 0.5 s windows (CPU)."""
    t, out = results["targets"], []
    for c in results["cases"]:
        if c["case"] == "raw" or c["rate_hz_asked"] != DEVICE_RATE_HZ:
            continue  # the bare reader is the baseline, not the driver
        where = f"{c['case']} at {DEVICE_RATE_HZ:g} Hz"
        lat, cpu = (None if s is None else s["median"] for s in (c["latency_us"]["p50"], c["cpu_percent"]))
        if lat is None or lat > t["latency_p50_us"]:
            shown = "none measured" if lat is None else f"{lat:.0f} µs"
            out.append(f"{where}: last byte → pose p50 {shown} > {t['latency_p50_us']:g} µs")
        if cpu is None or cpu >= t["cpu_percent"]:
            shown = "none measured" if cpu is None else f"{cpu:.2f} %"
            out.append(f"{where}: CPU {shown} of a core ≥ {t['cpu_percent']:g} %")
    return out


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b


def table(results: dict) -> str:
    """Markdown table of ``run``'s results: medians, with (min–max) over rounds or windows."""

    f = median_range
    rows = [
        "| case | rate | records/s | latency p50 (µs) | latency p99 (µs) | driver share p50 "
        "(µs) | CPU % of a core | CPU µs/record | mismatched |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in results["cases"]:
        rate = "60 Hz" if c["rate_hz_asked"] == 60.0 else "flat out (115200 baud)"
        rows.append(
            f"| {c['case']} | {rate} | {c['records_per_s']['median']:.0f} | "
            f"{f(c['latency_us']['p50'], 0)} | {f(c['latency_us']['p99'], 0)} | "
            f"{f(c['driver_share_us']['p50'], 0)} | {f(c['cpu_percent'], 2)} | "
            f"{f(c['cpu_us_per_record'], 0)} | {c['mismatched']} |"
        )
    warm = results["warm_compute_us_per_record"]
    rows += [
        "",
        "Parse + calibrate per record, warm, no I/O (µs): " + ", ".join(f"{k} {f(v, 1)}" for k, v in warm.items()),
        "",
        "Against the bare pyserial reader in the same round: "
        + ", ".join(f"{k} ×{f(v, 2)}" for k, v in results["ratios"].items()),
        f"Targets: latency p50 ≤ {results['targets']['latency_p50_us']:.0f} µs, "
        f"CPU < {results['targets']['cpu_percent']:.0f} % of a core at the device rate.",
    ]
    return "\n".join(rows)
