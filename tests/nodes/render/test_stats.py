"""Frame statistics over a window."""

from __future__ import annotations

import pytest

from liquidlab.nodes.render.stats import FrameStats


def test_fps_and_percentiles_of_a_steady_run_with_one_hitch():
    stats = FrameStats(window=101)
    for k in range(101):
        draw = 0.050 if k == 50 else 0.004
        stats.add(k * 0.010, k * 0.010 + draw)
    s = stats.summary()
    assert s["fps"] == pytest.approx(100.0, rel=0.05)
    assert s["frame_ms_p50"] == pytest.approx(4.0)
    assert 4.0 < s["frame_ms_p99"] <= 50.0


def test_the_window_forgets_old_frames():
    stats = FrameStats(window=10)
    for k in range(10):
        stats.add(k, k + 0.5)
    for k in range(10, 20):
        stats.add(k * 1.0, k + 0.001)
    assert len(stats) == 10 and stats.percentile(99) == pytest.approx(1.0)


def test_empty_and_bad_input():
    stats = FrameStats()
    assert stats.summary() == {"fps": 0.0, "frame_ms_p50": 0.0, "frame_ms_p99": 0.0}
    with pytest.raises(ValueError, match="before start"):
        stats.add(2.0, 1.0)
    with pytest.raises(ValueError, match="window"):
        FrameStats(window=1)
