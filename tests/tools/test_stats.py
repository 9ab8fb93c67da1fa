"""TopicStats, the figures of `topic hz`, `bw` and `delay`, against sums done by hand."""

from __future__ import annotations

import pytest

from liquidlab.tools.stats import TopicStats

MS = 1_000_000  # ns


def test_delay_is_arrival_minus_publish_time_over_the_window():
    stats = TopicStats(window_s=1.0)
    # publisher a: 10 ms apart, arriving 2, 4 and 9 ms after their publish times
    for seq, age in ((1, 2), (2, 4), (3, 9)):
        stats.add("a", seq, seq * 10 * MS, 100, seq * 10 * MS + age * MS)
    stats.add("b", 1, 5 * MS, 100, 5 * MS + 1 * MS)  # another publisher: 1 ms
    stats.add("a", 3, 30 * MS, 100, 30 * MS + 500 * MS)  # a duplicate (latched re-send): not counted
    stats.add("b", 2, 15 * MS, 100)  # not timed: counted, no delay
    delay = stats.summary()["delay_ms"]
    assert sorted(stats.delays_ms()) == pytest.approx([1, 2, 4, 9])
    assert delay["mean"] == pytest.approx(4.0) and delay["p50"] == pytest.approx(3.0)
    assert delay["min"] == pytest.approx(1.0) and delay["max"] == pytest.approx(9.0)
    assert delay["p99"] == pytest.approx(9 - 0.03 * 5)  # numpy's linear interpolation: 8.85
    assert stats.received == 5


def test_delay_keeps_only_the_window_of_publisher_time():
    stats = TopicStats(window_s=0.1)
    stats.add("a", 1, 0, 10, 50 * MS)  # 50 ms old, published at 0
    stats.add("a", 2, 200 * MS, 10, 203 * MS)  # 200 ms later: the first is out of the window
    assert list(stats.delays_ms()) == pytest.approx([3.0])


def test_no_samples_gives_no_figures():
    assert TopicStats().summary()["delay_ms"] == {k: None for k in ("min", "max", "mean", "std", "p50", "p99")}


def test_a_publisher_silent_for_a_window_leaves_the_figures():
    """A node killed and respawned publishes under a new id: the old id's samples must not
    double the rate. 100 Hz from "old" for 1 s, then 100 Hz from "new", window 1 s."""
    stats = TopicStats(window_s=1.0)
    for seq in range(1, 101):
        stats.add("old", seq, seq * 10 * MS, 100, seq * 10 * MS)
    for seq in range(1, 101):
        t = 1500 * MS + seq * 10 * MS
        stats.add("new", seq, t, 200, t)
    stats.expire(2000 * MS)  # "old" last arrived at 1.0 s: 1.0 s ago, kept
    assert stats.rate() == pytest.approx(200.0) and stats.summary()["publishers"] == 2
    stats.expire(2500 * MS + 1)  # more than a window: gone
    summary = stats.summary()
    assert summary["rate_hz"] == pytest.approx(100.0) and summary["publishers"] == 1
    assert summary["size_B"]["mean"] == 200 and summary["received"] == 200
    stats.expire(10_000 * MS)  # both silent: nothing left to report a rate of
    assert stats.rate() == 0.0 and stats.summary()["delay_ms"]["mean"] is None
