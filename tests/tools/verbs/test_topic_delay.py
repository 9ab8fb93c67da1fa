"""`topic delay`'s report line, from TopicStats summaries."""

from __future__ import annotations

from liquidlab.tools.stats import TopicStats
from liquidlab.tools.verbs.topic_delay import _line

MS = 1_000_000  # ns


def test_the_line_gives_the_delays_in_ms():
    stats = TopicStats()
    for seq, age in ((1, 2), (2, 4)):
        stats.add("a", seq, seq * 10 * MS, 100, seq * 10 * MS + age * MS)
    assert _line(stats.summary()) == (
        "average delay: 3.000 ms (p50 3.000 p99 3.980 min 2.000 max 4.000 std 1.000 ms; 2 received, 0 lost)"
    )


def test_untimed_messages_give_a_line_without_figures():
    stats = TopicStats()
    stats.add("a", 1, 0, 100)
    stats.add("a", 3, 10 * MS, 100)
    assert _line(stats.summary()) == "no timed message (2 received, 1 lost)"
