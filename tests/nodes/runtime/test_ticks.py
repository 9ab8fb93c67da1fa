"""TickTimes tells a tick that waited from one that worked."""

from __future__ import annotations

import time

from liquidlab.nodes.runtime.ticks import KEPT, TickTimes


def test_a_waiting_tick_costs_wall_time_and_a_working_tick_cpu_time():
    ticks = TickTimes()
    assert ticks.summary() is None
    with ticks.timed():
        time.sleep(0.03)  # waits (as a tick starved of a core does)
    with ticks.timed():
        end = time.thread_time() + 0.02
        while time.thread_time() < end:  # works
            pass
    (wait_wall, work_wall), (wait_cpu, work_cpu) = ticks.wall_ms, ticks.cpu_ms
    assert wait_wall >= 30 and wait_cpu < wait_wall / 3
    assert work_cpu >= 20 and work_wall >= work_cpu - 0.5  # two clocks: a little apart
    s = ticks.summary()
    assert s["n"] == 2 and s["p50"] >= s["cpu_p50"]


def test_only_the_newest_ticks_are_kept():
    ticks = TickTimes()
    for _ in range(KEPT + 5):
        with ticks.timed():
            pass
    assert ticks.summary()["n"] == KEPT
