"""Windowed rate, bandwidth and delay of a topic as its publishers saw them (pure; no sockets).

The estimate uses each message's envelope: the publisher's sequence number and its publish time
(t_pub, ns). Rate = (messages the publisher sent in the window) / (publisher time the window
spans), so it describes the publisher, not this tool: a message this tool lost still counts as
sent (its sequence number is skipped) and shows up as a gap. A publisher silent for a whole
window leaves the figures (`expire`).

Delay = arrival here - t_pub, both wall-clock ns (`time.time_ns`): the age of a message when
this tool got it, encoding, the hub and this tool's own wake-up included (and, in a burst of
more than a round's deliveries, its wait in this tool's queue). On one host both
clocks are the same; across hosts (a tcp graph) the figure is off by their difference. `play`
sends recorded messages as they were, publish times included: their delay is their age since
they were recorded.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np


@dataclass
class _Sample:
    seq: int
    t_pub: int
    nbytes: int
    arrived: int | None  # wall-clock ns when this tool got it (None: not timed)


class TopicStats:
    """Per-publisher samples over a sliding window of publisher time."""

    def __init__(self, window_s: float = 10.0):
        self.window_ns = int(window_s * 1e9)
        self.samples: dict[str, collections.deque[_Sample]] = {}
        self.gaps = 0
        self.received = 0
        self._last_seq: dict[str, int] = {}

    def add(self, publisher: str, seq: int, t_pub: int, nbytes: int, arrived: int | None = None) -> None:
        last = self._last_seq.get(publisher)
        if last is not None and seq <= last:
            return  # duplicate (a latched re-send)
        if last is not None and seq > last + 1:
            self.gaps += seq - last - 1
        self._last_seq[publisher] = seq
        self.received += 1
        window = self.samples.setdefault(publisher, collections.deque())
        window.append(_Sample(seq, t_pub, nbytes, arrived))
        while window and t_pub - window[0].t_pub > self.window_ns:
            window.popleft()

    def expire(self, now_ns: int) -> None:
        """Forget each publisher last heard from more than a window ago (by arrival, this tool's
        clock; by publish time where untimed): one that stopped, or came back under a new id
        (a respawned node), no longer adds its old rate, bandwidth and delays to the report."""
        for publisher, window in list(self.samples.items()):
            last = window[-1]
            if now_ns - (last.arrived if last.arrived is not None else last.t_pub) > self.window_ns:
                del self.samples[publisher]

    def rate(self) -> float:
        """Messages per second summed over publishers (0 until two samples)."""
        total = 0.0
        for window in self.samples.values():
            if len(window) >= 2 and window[-1].t_pub > window[0].t_pub:
                total += (window[-1].seq - window[0].seq) * 1e9 / (window[-1].t_pub - window[0].t_pub)
        return total

    def intervals_ms(self) -> np.ndarray:
        """Publish intervals between consecutive received messages of one publisher (ms)."""
        parts = []
        for window in self.samples.values():
            t = np.array([s.t_pub for s in window], dtype=np.float64)
            seq = np.array([s.seq for s in window])
            if len(t) >= 2:
                parts.append(np.diff(t)[np.diff(seq) == 1] / 1e6)
        return np.concatenate(parts) if parts else np.empty(0)

    def bandwidth(self) -> float:
        """Bytes per second: the mean message size times the publisher rate."""
        sizes = [s.nbytes for w in self.samples.values() for s in w]
        return float(np.mean(sizes)) * self.rate() if sizes else 0.0

    def sizes(self) -> np.ndarray:
        return np.array([s.nbytes for w in self.samples.values() for s in w], dtype=np.float64)

    def delays_ms(self) -> np.ndarray:
        """Arrival minus publish time of each timed message in the window (ms)."""
        return np.array(
            [(s.arrived - s.t_pub) / 1e6 for w in self.samples.values() for s in w if s.arrived is not None],
            dtype=np.float64,
        )

    def summary(self) -> dict:
        return {
            "rate_hz": self.rate(),
            "bandwidth_Bps": self.bandwidth(),
            "received": self.received,
            "gaps": self.gaps,
            "publishers": len(self.samples),
            "interval_ms": _describe(self.intervals_ms(), "min", "max", "mean", "std"),
            "size_B": _describe(self.sizes(), "min", "max", "mean"),
            "delay_ms": _describe(self.delays_ms(), "min", "max", "mean", "std", "p50", "p99"),
        }


def _describe(values: np.ndarray, *figures: str) -> dict:
    """The named figures (min, max, mean, std, p50, p99) of `values` (None for each when there are none)."""
    if not len(values):
        return dict.fromkeys(figures)
    every = dict(zip(("min", "p50", "p99", "max"), np.percentile(values, [0, 50, 99, 100]), strict=True))
    every.update(mean=values.mean(), std=values.std())
    return {k: float(every[k]) for k in figures}
