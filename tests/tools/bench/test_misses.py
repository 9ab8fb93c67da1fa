"""`misses()` of the graph, liquid, input and record suites: what `liquidlab bench --check` fails on.

Each results dict is shaped as the suite's `run()` returns it, built with the suite's own helpers
where it has them; its `table()` renders it, so the shape is the one the suite writes.
"""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.tools.bench import graph, liquid, record, spread
from liquidlab.tools.bench import input as input_bench

# -- graph -------------------------------------------------------------------------------------


def graph_results(direct=100.0, proxy=150.0, node=190.0, node_p99=380.0, node_tput=900.0, hz_error=2e-5) -> dict:
    """Three repeats alike of every case, through `summarise` as `run` does; latencies in µs."""
    p50s = {"direct": direct, "proxy": proxy, "node": node, "node_tcp": 1.1 * node, "node_curve": 1.2 * node}
    p50s |= {"direct_interleaved": direct, "proxy_interleaved": proxy, "hub_interleaved": proxy}
    p50s |= {"node_interleaved": node}
    lat = {c: [{"p50": v, "p99": 2 * v, "count": 400}] * 3 for c, v in p50s.items()}
    lat["node"] = [{"p50": node, "p99": node_p99, "count": 400}] * 3
    tput = {"proxy": [1000.0] * 3, "proxy2": [1100.0] * 3, "node": [node_tput] * 3}
    tput |= {"node_tcp": [0.7 * node_tput] * 3, "node_curve": [0.3 * node_tput] * 3}
    received = {c: [1000] * 3 for c in tput}
    hz = [
        {"target_hz": rate, "publisher_hz": rate, "topic_hz": rate * (1 + hz_error), "error": hz_error, "gaps": 0}
        for rate in (1000.0, 120.0)
    ]
    return graph.summarise(lat, tput, received, hz, 400)


def test_graph_misses_nothing_when_every_figure_meets_its_target():
    results = graph_results()
    assert "| 1 KB latency p50 (µs)" in graph.table(results)
    assert graph.misses(results) == []
    assert graph.misses(graph_results(node=200.0)) == [], "×2 of direct is within ≤ ×2"


@pytest.mark.parametrize(
    "figures, said",
    [
        ({"proxy": 100.0}, "node API 1 KB p50 over raw proxy ×1.9 > ×1.5"),
        ({"direct": 50.0}, "node API 1 KB p50 over raw direct ×3.8 > ×2"),
        ({"node_p99": 2500.0}, "node API 1 KB p99 2500 µs > 2000 µs"),
        ({"node_p99": None}, "node API 1 KB p99 none measured > 2000 µs"),
        ({"node_tput": 500.0}, "node API 400 KB msg/s over raw proxy ×0.5 < ×0.6"),
    ],
)
def test_graph_misses_name_the_figure_that_missed(figures, said):
    assert graph.misses(graph_results(**figures)) == [said]


def test_graph_misses_name_each_topic_hz_rate_whose_error_is_over_one_percent():
    assert graph.misses(graph_results(hz_error=0.02)) == [
        "topic hz at 1000 Hz: error 2.000 % > 1 %",
        "topic hz at 120 Hz: error 2.000 % > 1 %",
    ]


# -- liquid ------------------------------------------------------------------------------------


def tick_stats(p50: float, p99: float) -> dict:
    """`liquid._stats` of 100 ticks (ms): 90 at p50, 10 at p99, wall and CPU alike."""
    times = np.array([p50] * 90 + [p99] * 10)
    return liquid._stats((times, times))


def liquid_results(busy=(0.5, 1.1), moving=0.33, paced=0.63, idle=0.005, warm_level=0.06, per_guest=0.05) -> dict:
    level_row = {"p50": 0.06, "p99": 0.1, "n": 599, "steps_median": 1.0, "steps_max": 2, "residual_max": 3e-12}
    return {
        "suite": "liquid",
        "quick": True,
        "targets_ms": liquid.TARGETS_MS,
        "ticks": {
            "busy": {**tick_stats(*busy), "particles": 440, "ripple_substeps": 2},
            "moving_cup": {**tick_stats(moving, 2.0), "pose_hz": 60.0, "path": "first 40% of the path"},
            "moving_cup_paced": tick_stats(paced, 4.1),
            "idle": tick_stats(idle, 0.01),
            "idle_over_busy": 0.01,
            "baseline_100_numpy_ops": tick_stats(0.1, 0.2),
            "busy_over_baseline": 5.0,
        },
        "level": {
            "solvers": {"newton rtol=1e-09": level_row | {"speedup_vs_bisection": 12.6}},
            "model_warm_solve": tick_stats(warm_level, 0.1),
        },
        "guests": {
            "rows": [tick_stats(0.4 + k * per_guest, 1.0) | {"guests": k, "level_error": 3e-10} for k in range(5)],
            "per_guest_ms": per_guest,
        },
        "plots": ["liquid_level_pareto.png"],
    }


def test_liquid_misses_nothing_when_every_figure_meets_its_target():
    results = liquid_results()
    assert "| idle scene tick |" in liquid.table(results)
    assert liquid.misses(results) == []
    assert liquid.misses(liquid_results(busy=(1.0, 3.0))) == [], "the bounds are ≤"


@pytest.mark.parametrize(
    "figures, said",
    [
        ({"busy": (1.2, 1.5)}, "busy lab tick p50 1.200 ms > 1 ms"),
        ({"busy": (0.5, 3.5)}, "busy lab tick p99 3.500 ms > 3 ms"),
        ({"moving": 1.1}, "moving cup tick p50 1.100 ms > 1 ms"),
        ({"paced": 1.3}, "moving cup tick in real time p50 1.300 ms > 1 ms"),
        ({"idle": 0.2}, "idle scene tick p50 0.200 ms > 0.1 ms"),
        ({"warm_level": 0.4}, "warm level solve p50 0.400 ms > 0.3 ms"),
        ({"per_guest": 0.12}, "cost of a guest in a host (slope) 0.120 ms > 0.1 ms"),
    ],
)
def test_liquid_misses_name_the_figure_that_missed(figures, said):
    assert liquid.misses(liquid_results(**figures)) == [said]


# -- input -------------------------------------------------------------------------------------


def input_results(latency_us: dict | None = None, cpu_pct: dict | None = None) -> dict:
    """One round of each case, through `_combine` as `run` does; `latency_us` and `cpu_pct` by
    (case, rate) where a case's figure is not the default (450 µs, 2.5 % of a core)."""
    latency_us, cpu_pct = latency_us or {}, cpu_pct or {}
    rates = (input_bench.DEVICE_RATE_HZ, input_bench.LINE_RATE_HZ)
    cases = []
    for key in [(name, rate) for rate in rates for name in ("raw", "ascii", "binary")]:
        lat, cpu = latency_us.get(key, 450.0), cpu_pct.get(key, 2.5)
        one_round = {
            "records_per_s": 60.0,
            "mismatched": 0,
            "latency_us": {"p50": lat, "p99": 2 * lat, "max": 3 * lat},
            "driver_share_us": {"p50": 50.0, "p99": 90.0, "max": 120.0},
            "cpu_percent": [cpu] * 5,
            "cpu_us_per_record": [cpu * 1e4 / 60.0] * 5,
        }
        cases.append(input_bench._combine(*key, [one_round]))
    return {
        "suite": "input",
        "quick": True,
        "seconds_per_case": 1.2,
        "rounds": 1,
        "cases": cases,
        "warm_compute_us_per_record": {"ascii": spread([20.0]), "binary": spread([15.0])},
        "ratios": {"ascii_60hz_latency_p50_over_raw": spread([1.3]), "binary_line_cpu_per_record_over_raw": None},
        "targets": input_bench.TARGETS,
    }


def test_input_misses_nothing_when_the_driver_meets_its_targets_at_the_device_rate():
    results = input_results()
    assert "Targets: latency p50 ≤ 1000 µs" in input_bench.table(results)
    assert input_bench.misses(results) == []


def test_input_misses_leave_out_the_baseline_and_the_line_rate():
    line, device = input_bench.LINE_RATE_HZ, input_bench.DEVICE_RATE_HZ
    slow = {("raw", device): 1500.0, ("ascii", line): 1500.0, ("binary", line): 1500.0}
    busy = {("raw", device): 9.0, ("binary", line): 9.0}
    assert input_bench.misses(input_results(slow, busy)) == []


@pytest.mark.parametrize(
    "latency_us, cpu_pct, said",
    [
        ({("binary", 60.0): 1500.0}, None, "binary at 60 Hz: last byte → pose p50 1500 µs > 1000 µs"),
        ({("ascii", 60.0): 1200.0}, None, "ascii at 60 Hz: last byte → pose p50 1200 µs > 1000 µs"),
        (None, {("ascii", 60.0): 6.0}, "ascii at 60 Hz: CPU 6.00 % of a core ≥ 5 %"),
        (None, {("binary", 60.0): 5.0}, "binary at 60 Hz: CPU 5.00 % of a core ≥ 5 %"),
    ],
)
def test_input_misses_name_the_figure_that_missed(latency_us, cpu_pct, said):
    assert input_bench.misses(input_results(latency_us, cpu_pct)) == [said]


# -- record ------------------------------------------------------------------------------------


def lateness(p99: float) -> dict:
    return {"p50": 0.05, "p99": p99, "max": 2 * p99, "n": 3000}


def playback(play_p99: float, grids_every: int = 0) -> dict:
    """`bench_playback`'s shape: two trials of each player, the baseline as late as this VM makes it."""

    def trial(p99: float) -> dict:
        return {
            "send_lateness_ms": lateness(p99),
            "cpu_pct": 4.0,
            "machine_busy_cores": 0.3,
            "received": 3000,
            "arrival_error_ms": lateness(p99),
        }

    return {
        "loadavg_before": 0.4,
        "messages": 3000,
        "grids_every": grids_every,
        "machine_stalls": {"stalled_pct": 0.5, "count": 3, "max_ms": 4.0},
        "baseline_sleep": record._over_trials([trial(13.2), trial(13.2)]),
        "play": record._over_trials([trial(play_p99), trial(play_p99)]),
    }


def record_results(lost: dict | None = None, play_p99=0.9, chunked_p99=1.1, info_s=0.2) -> dict:
    """`run`'s shape; `lost` by the rate asked (MB/s) where a run lost messages."""
    lost = lost or {}
    throughput = [
        {
            "target_mb_s": mb,
            "offered_mb_s": mb + 0.1,
            "sent": 1000 * mb,
            "recorded": 1000 * mb - lost.get(mb, 0),
            "lost": lost.get(mb, 0),
            "gaps": lost.get(mb, 0),
            "file_mb": 10.0 * mb,
            "sender_behind_s": 0.0,
            "recorder_catch_up_s": 0.1,
        }
        for mb in (25.0, 50.0, 75.0, 100.0)
    ]
    seconds = {"p50": info_s, "p99": info_s, "max": info_s, "n": 7}
    return {
        "writer_only": {"mb_per_s": 200.0, "messages_per_s": 24000.0},
        "throughput": throughput,
        "playback": playback(play_p99),
        "playback_chunked": playback(chunked_p99, grids_every=10),
        "info": {
            "file_gb": 1.0,
            "messages": 20000,
            "api_s": seconds,
            "cli_s": seconds,
            "baseline_stock_get_summary_s": seconds,
            "api_over_stock": 1.0,
        },
        "quick": False,
        "targets": record.TARGETS,
    }


def test_record_misses_nothing_when_every_figure_meets_its_target():
    results = record_results()
    assert "| play | 2 |" in record.table(results)
    assert record.misses(results) == [], "the baseline's lateness is no target"
    assert record.misses(record_results(lost={75.0: 3, 100.0: 40})) == [], "losses above 50 MB/s are no miss"


@pytest.mark.parametrize(
    "figures, said",
    [
        ({"lost": {50.0: 3}}, "recording mixed messages: none lost up to 25.1 MB/s < 50 MB/s"),
        ({"lost": {25.0: 1}}, "recording mixed messages: none lost up to 0.0 MB/s < 50 MB/s"),
        ({"play_p99": 12.5}, "playback: send lateness p99 12.50 ms > 2 ms"),
        ({"chunked_p99": 3.0}, "playback_chunked: send lateness p99 3.00 ms > 2 ms"),
        ({"info_s": 1.2}, "info on a 1.00 GB file as a process 1.20 s ≥ 1 s"),
    ],
)
def test_record_misses_name_the_figure_that_missed(figures, said):
    assert record.misses(record_results(**figures)) == [said]
