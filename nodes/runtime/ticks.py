"""`TickTimes`: what a node's ticks cost, as wall time and as the thread's own CPU time.

On a shared machine the two differ by the time the tick waited for a core; `node info` shows
both, so a slow tick can be told from a starved one.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

KEPT = 1000  # the newest ticks summarised


class TickTimes:
    """Wall and CPU milliseconds of the last KEPT ticks."""

    def __init__(self) -> None:
        self.wall_ms: collections.deque[float] = collections.deque(maxlen=KEPT)
        self.cpu_ms: collections.deque[float] = collections.deque(maxlen=KEPT)

    @contextmanager
    def timed(self) -> Iterator[None]:
        wall, cpu = time.perf_counter(), time.thread_time()
        try:
            yield
        finally:
            self.wall_ms.append(1e3 * (time.perf_counter() - wall))
            self.cpu_ms.append(1e3 * (time.thread_time() - cpu))

    def summary(self) -> dict | None:
        """{"p50", "p99", "cpu_p50", "cpu_p99", "n"} in ms (p50/p99: wall), or None before a tick."""
        if not self.wall_ms:
            return None
        wall, cpu = np.array(self.wall_ms), np.array(self.cpu_ms)
        return {
            "p50": float(np.median(wall)),
            "p99": float(np.percentile(wall, 99)),
            "cpu_p50": float(np.median(cpu)),
            "cpu_p99": float(np.percentile(cpu, 99)),
            "n": len(wall),
        }
