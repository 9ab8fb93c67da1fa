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
    stats.add("b", 1, 5 * MS, 100, 5 * MS + 1 * MS)           # another publisher: 1 ms
    stats.add("a", 3, 30 * MS, 100, 30 * MS + 500 * MS)        # a duplicate (latched re-send): not counted
    stats.add("b", 2, 15 * MS, 100)                            # not timed: counted, no delay
    delay = stats.summary()["delay_ms"]
    assert sorted(stats.delays_ms()) == pytest.approx([1, 2, 4, 9])
    assert delay["mean"] == pytest.approx(4.0) and delay["p50"] == pytest.approx(3.0)
    assert delay["min"] == pytest.approx(1.0) and delay["max"] == pytest.approx(9.0)
    assert delay["p99"] == pytest.approx(9 - 0.03 * 5)        # numpy's linear interpolation: 8.85
    assert stats.received == 5


def test_delay_keeps_only_the_window_of_publisher_time():
    stats = TopicStats(window_s=0.1)
    stats.add("a", 1, 0, 10, 50 * MS)                # 50 ms old, published at 0
    stats.add("a", 2, 200 * MS, 10, 203 * MS)        # 200 ms later: the first is out of the window
    assert list(stats.delays_ms()) == pytest.approx([3.0])


def test_no_samples_gives_no_figures():
    assert TopicStats().summary()["delay_ms"] == {k: None for k in ("min", "max", "mean", "std", "p50", "p99")}
