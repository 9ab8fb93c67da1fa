"""The benchmarks' Pacer: ticks at a fixed rate, sleeping between them, no burst after a stall."""

import time

from liquidlab.tools.bench import Pacer


def test_ticks_are_a_period_apart():
    pacer = Pacer(200.0)
    start = time.perf_counter()
    for _ in range(10):
        pacer.wait()
    assert time.perf_counter() - start >= 10 * 0.005 - 1e-4  # sleep never returns early


def test_a_stall_is_not_made_up_by_a_burst_of_ticks():
    pacer = Pacer(100.0)
    pacer.wait()
    time.sleep(0.05)  # a stall of five periods
    t = time.perf_counter()
    for _ in range(3):  # the first runs at once, each of the others a period later
        pacer.wait()
    assert time.perf_counter() - t >= 2 * 0.01 - 1e-4
