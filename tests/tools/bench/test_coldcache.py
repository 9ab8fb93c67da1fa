"""`bench graph`'s cold-cache timings: the steps timed do the real work, and the table's factors."""

from __future__ import annotations

import numpy as np

from liquidlab.messages import Particles, codec
from liquidlab.tools.bench import coldcache


def test_the_timed_steps_encode_and_decode_the_benchs_message():
    todo = coldcache.steps()
    frames = todo["encode"]()
    envelope = todo["envelope"]()
    assert (envelope.topic, envelope.type, envelope.publisher) == ("/bench/data", "Particles", "bench_tx")
    msg = todo["payload"]()
    assert isinstance(msg, Particles) and msg.positions.shape == (37, 3) and msg.colours.shape == (37, 4)
    # The encode step's frames decode to the same message as the payload step's.
    decoded = codec.decode([bytes(f) for f in frames], Particles)[1]
    np.testing.assert_array_equal(decoded.positions, msg.positions)
    np.testing.assert_array_equal(decoded.colours, msg.colours)


def test_the_sweep_writes_every_cache_line_of_its_memory():
    sweep = coldcache.Sweep()
    before = bytes(sweep._memory)
    sweep()
    after = bytes(sweep._memory)
    changed = [i for i in range(len(before)) if before[i] != after[i]]
    assert changed == list(range(0, coldcache.SWEEP_BYTES, 64))


def test_the_table_gives_each_steps_factor_and_none_for_the_timing_itself():
    costs = {
        "payload": {"warm_us": 3.0, "cold_us": {"median": 30.0, "p10": 25.0, "p90": 40.0}},
        coldcache.TIMING: {"warm_us": 0.02, "cold_us": {"median": 1.5, "p10": 0.7, "p90": 2.4}},
    }
    rows = coldcache.table(costs).splitlines()
    assert rows[2] == "| payload | 3.00 | 30.0 (25.0–40.0) | ×10 |"
    assert rows[3].endswith("| 1.5 (0.7–2.4) |  |")


def test_a_quick_run_reports_every_step(monkeypatch):
    monkeypatch.setattr(coldcache, "COLD_CALLS", 8)
    costs = coldcache.run(quick=True)
    assert set(costs) == set(coldcache.steps())
    for c in costs.values():
        assert c["warm_us"] > 0 and min(c["cold_us"].values()) > 0
