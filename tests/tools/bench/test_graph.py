"""`bench graph`'s arithmetic: figures paired repeat by repeat, and the table that shows them."""

from __future__ import annotations

import math
import multiprocessing
import time

import pytest

from liquidlab.tools.bench.graph import INTERVAL_S, _run_case, _turn_wait, _wait_turn, summarise, table


def _repeats(p50s: dict[str, list[float]]) -> dict[str, list[dict]]:
    return {c: [{"p50": v, "p99": 10 * v, "count": 400} for v in values] for c, values in p50s.items()}


@pytest.fixture
def results():
    # Three repeats in which the hop cost moved (the proxy 100, 300, 200 µs) and the node API
    # added 200, 30 and 20 µs: repeat-by-repeat ratios 3.0, 1.1, 1.1, but medians 300 / 200 = 1.5.
    lat = _repeats(
        {
            "direct": [50.0, 150.0, 100.0],
            "proxy": [100.0, 300.0, 200.0],
            "node": [300.0, 330.0, 220.0],
            "node_tcp": [330.0, 330.0, 330.0],
            "node_curve": [600.0, 660.0, 440.0],
            # the interleaved run: the node API 1.5, 1.2, 1.4 times the proxy
            "direct_interleaved": [80.0, 90.0, 100.0],
            "proxy_interleaved": [100.0, 100.0, 100.0],
            "node_interleaved": [150.0, 120.0, 140.0],
            # the hub's hop with raw ends: +10, +20, -10 µs on the proxy's
            "hub_interleaved": [110.0, 120.0, 90.0],
        }
    )
    tput = {
        "proxy": [1000.0, 2000.0, 4000.0],
        "proxy2": [2000.0, 2000.0, 2000.0],
        "node": [900.0, 1000.0, 3000.0],
        "node_tcp": [900.0, 1000.0, 3000.0],
        "node_curve": [300.0, 250.0, 1500.0],
    }
    received = {c: [1000, 1000, 1000] for c in tput}
    hz = [
        {"target_hz": 1000.0, "publisher_hz": 1000.0, "topic_hz": 999.0, "error": 0.001, "gaps": 0},
        {"target_hz": 120.0, "publisher_hz": 120.0, "topic_hz": 120.0, "error": 0.0, "gaps": 0},
    ]
    return summarise(lat, tput, received, hz, 400)


def test_ratios_are_taken_repeat_by_repeat_not_between_medians(results):
    ratios = results["ratios"]
    assert ratios["node_p50_over_proxy_p50"] == pytest.approx({"median": 1.1, "min": 1.1, "max": 3.0})
    assert ratios["node_p50_over_direct_p50"]["median"] == pytest.approx(2.2)
    assert ratios["node_tput_over_proxy_tput"] == pytest.approx({"median": 0.75, "min": 0.5, "max": 0.9})
    assert ratios["node_curve_p50_over_node_p50"]["median"] == pytest.approx(2.0)
    assert results["latency_us"]["node"]["p50"]["median"] == 300.0 and results["runs"] == 3


def test_what_the_node_api_adds_to_the_hop_is_reported_in_microseconds(results):
    assert results["ratios"]["node_p50_minus_proxy_p50_us"] == pytest.approx(
        {"median": 30.0, "min": 20.0, "max": 200.0}
    )
    rows = [r for r in table(results).splitlines() if "minus raw proxy (µs, paired)" in r]
    assert len(rows) == 1 and "| 30 (20–200) |" in rows[0]


def test_the_table_shows_the_targets_beside_the_measured_ratios(results):
    text = table(results)
    assert "×1.10 of proxy, ×2.20 of direct | ≤ ×1.5, ≤ ×2 |" in text
    assert "×0.75 (0.50–0.90) | ≥ ×0.6 |" in text
    assert "error 0.100 % | ≤ 1 % |" in text


def test_the_interleaved_run_is_paired_repeat_by_repeat_and_shown_in_its_own_row(results):
    ratios = results["ratios"]
    assert ratios["interleaved_node_p50_over_proxy_p50"] == pytest.approx({"median": 1.4, "min": 1.2, "max": 1.5})
    assert ratios["interleaved_node_p50_minus_proxy_p50_us"]["median"] == pytest.approx(40.0)
    assert ratios["interleaved_node_p50_over_direct_p50"]["median"] == pytest.approx(1.4)
    rows = [r for r in table(results).splitlines() if "interleaved" in r]
    assert len(rows) == 1 and "| 140 (120–150) | ×1.40 of proxy, ×1.40 of direct" in rows[0], rows
    assert "node API minus raw proxy 40 (20–50) µs" in rows[0]


def test_the_hub_hop_and_the_node_api_split_what_the_node_api_adds(results):
    """node - proxy of the interleaved run in two, repeat by repeat: the hub's hop with raw ends
    against the raw proxy (10, 20, -10 µs) and the node API against that hop (40, 0, 50 µs)."""
    ratios = results["ratios"]
    assert ratios["interleaved_hub_p50_minus_proxy_p50_us"] == pytest.approx(
        {"median": 10.0, "min": -10.0, "max": 20.0}
    )
    assert ratios["interleaved_node_p50_minus_hub_p50_us"] == pytest.approx({"median": 40.0, "min": 0.0, "max": 50.0})
    rows = [r for r in table(results).splitlines() if "through the hub with raw pyzmq ends" in r]
    assert len(rows) == 1 and "| | 110 (90–120) | |" in rows[0], rows
    assert "the hub minus raw proxy 10 (-10–20) µs, node API minus this 40 (0–50) µs" in rows[0]


@pytest.mark.timeout(60)
def test_raw_pyzmq_ends_reach_each_other_through_a_real_hub():
    """The hub case: a raw PUB and SUB, no node API, through a hub process (what any program
    with ZeroMQ alone would do); every message arrives, each later than it was sent. (The raw
    SUB takes topic "t" only: a node API sender's messages would not reach it.)"""
    report = _run_case("hub", 40, INTERVAL_S, big=False)
    assert report["count"] == 40
    assert all(0 < us < 1e6 for us in report["lat_us"])


def test_a_sender_waits_for_the_start_then_for_its_turn():
    """Message k of a case with offset o goes at start + o + k * interval, not before."""
    start = multiprocessing.Value("q", 0)
    waits = []

    def wait(seconds):
        waits.append(seconds)
        if not start.value:
            start.value = time.monotonic_ns() + 30_000_000  # set while the sender waits
        time.sleep(seconds)

    _wait_turn((start, 5_000_000), 2, 0.01, wait)
    assert time.monotonic_ns() >= start.value + 5_000_000 + 2 * 10_000_000
    assert waits[0] == 0.01 and len(waits) >= 2  # polled for the start, then slept to its turn


def test_a_node_sender_spins_only_for_waits_that_end_before_its_turn(graph):
    """`_turn_wait` with a real node (no hub in its graph): every wait it hands `spin_once`,
    rounded up to whole ms as `spin_once` rounds it, ends within the time left to the turn;
    the rest is slept. (Spinning the whole way sent up to 1 ms after the turn.)"""
    from liquidlab.nodes.runtime.node import Node

    node = Node(name="turns", graph_name=graph, auto_hub=False)
    spin_once, spun = node.spin_once, []  # (time left to the turn, the wait spin_once was given), s
    left = [0.0]

    def recorded(seconds):
        spun.append((left[0], seconds))
        spin_once(seconds)

    node.spin_once = recorded
    turn_wait = _turn_wait(node)

    def wait(seconds):  # what _wait_turn asks: the time left to the turn
        left[0] = seconds
        turn_wait(seconds)

    start = multiprocessing.Value("q", time.monotonic_ns())
    try:
        for k in range(1, 4):  # turns 7.5, 15 and 22.5 ms after the start
            _wait_turn((start, 0), k, 0.0075, wait)
    finally:
        node.close()
    assert spun, "spin_once was never used: the node did not serve its sockets while it waited"
    for to_turn, seconds in spun:
        assert math.ceil(seconds * 1000) / 1000 < to_turn + 1e-9
