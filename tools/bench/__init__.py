"""Benchmark suites for `liquidlab bench`: each module has run(out_dir, quick) -> dict and table(results) -> str.

The helpers here are the suites' common parts: pacing, timing loops, summaries and the JSON file.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

import numpy as np

from liquidlab.tools.stats import _describe

T = TypeVar("T")


def case(label: str, measure: Callable[..., T], *args, **kwargs) -> T:
    """`measure(*args, **kwargs)`, said on stderr as it starts and with its seconds when it ends:
    a suite runs for minutes, and a user should see which case it is in."""
    print(f"bench:   {label} ...", file=sys.stderr, flush=True)
    started = time.monotonic()
    result = measure(*args, **kwargs)
    print(f"bench:   {label}: {time.monotonic() - started:.0f} s", file=sys.stderr, flush=True)
    return result


class Pacer:
    """Sleeps until the next tick of a fixed rate, as a node's timer does between its ticks.

    A process that sleeps between ticks finds its caches and branch predictors cold when it
    wakes (on this VM a tick then costs about 1.5-2x a back-to-back one), so a tick timed
    while paced is what a running node sees, and one timed back to back is its lower bound.
    """

    def __init__(self, rate_hz: float):
        self._period = 1.0 / rate_hz
        self._due = time.perf_counter()

    def wait(self) -> None:
        self._due = max(self._due + self._period, time.perf_counter())
        time.sleep(max(0.0, self._due - time.perf_counter()))


def timed(fn: Callable[[], object], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall times and process CPU times (ms) of n calls of `fn`.

    On a shared machine the wall time includes waiting for a core; the CPU time does not.
    """
    wall, cpu = np.empty(n), np.empty(n)
    for i in range(n):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall[i] = (time.perf_counter() - t) * 1e3
        cpu[i] = (time.process_time() - c) * 1e3
    return wall, cpu


def describe(values: Iterable[float], *figures: str) -> dict:
    """`figures` of `values` (`tools.stats`'s names: p50, p99, min, max, mean, std) and their count n;
    each figure None when there are no values."""
    a = np.asarray(list(values), dtype=np.float64)
    return _describe(a, *(figures or ("p50", "p99"))) | {"n": int(a.size)}


def spread(values: Iterable[float | None]) -> dict | None:
    """Median, min and max of the values that are not None (None if there are none): how a
    figure moved over repeats or slices."""
    a = np.array([v for v in values if v is not None], dtype=np.float64)
    if not a.size:
        return None
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}


def median_range(s: dict | None, digits: int = 1) -> str:
    """A `spread` as `median (min–max)`, or a dash."""
    if not s:
        return "–"
    return f"{s['median']:.{digits}f} ({s['min']:.{digits}f}–{s['max']:.{digits}f})"


def wait_until(predicate: Callable[[], object], timeout_s: float, what: str) -> None:
    """Poll `predicate` every 20 ms; RuntimeError naming `what` if it is still false after `timeout_s`."""
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise RuntimeError(f"bench: {what} within {timeout_s:g} s")
        time.sleep(0.02)


def pareto(points, resolution: float = 0.0) -> list[int]:
    """Indices of the points (time, error, ...) that no other point beats: as low in every
    coordinate and lower in one. Times within ``resolution`` (relative) of each other tie:
    what a noisy machine cannot tell apart does not decide the front."""

    def beats(q, p) -> bool:
        low = [q[0] <= p[0] * (1 + resolution)] + [b <= a for a, b in zip(p[1:], q[1:], strict=True)]
        lower = [q[0] * (1 + resolution) < p[0]] + [b < a for a, b in zip(p[1:], q[1:], strict=True)]
        return all(low) and any(lower)

    return [i for i, p in enumerate(points) if not any(beats(q, p) for q in points)]


def write(out_dir: Path, suite: str, results: dict) -> dict:
    """Write `results` to out_dir/SUITE.json (making out_dir) and return them."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{suite}.json").write_text(json.dumps(results, indent=2))
    return results
