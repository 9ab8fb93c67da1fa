"""`bench scale`'s workloads are what they say, and the growth exponent is the log-log slope."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.tools.bench import scale


def test_particles_stay_in_flight_while_timed():
    model = scale.particles_in_flight(500)
    for _ in range(60):  # three times the ticks a point is timed over
        model.step()
    assert len(model.particles()[0]) == 500


def test_a_row_of_cups_has_every_other_one_filled_and_filling():
    scene = scale.row_of_cups(5)
    assert [c.volume_ml for c in scene.containers] == [150.0, 0.0, 150.0, 0.0, 150.0]
    assert [f.position[0] for f in scene.faucets] == pytest.approx([0.0, 0.24, 0.48])


@pytest.mark.parametrize("exponent", [0.5, 1.0, 2.0])
def test_the_slope_of_a_power_law_above_its_fixed_cost_is_its_exponent(exponent):
    sizes = np.array([10, 100, 1000, 10_000, 100_000])
    ms = 0.001 * sizes**exponent + np.array([5.0, 0, 0, 0, 0])  # a fixed cost at the small end only
    assert scale.slope(sizes, ms) == pytest.approx(exponent, abs=1e-9)


def test_the_table_has_a_row_per_sweep():
    point = {"p50": 1.0, "p25": 0.9, "p75": 1.2, "n": 3}
    res = {
        "sweeps": {
            "liquid tick / particles in flight": {"sizes": [10, 20], "points": {"10": point, "20": point}, "slope": 0.0}
        }
    }
    assert "| liquid tick / particles in flight | 10: 1.00 (0.90–1.20), 20: 1.00 (0.90–1.20) | 0.00 |" in scale.table(
        res
    )


def test_misses_name_each_target_missed_with_its_figure():
    def sweep(slope, points):
        return {"sizes": [int(k) for k in points], "points": {k: {"p50": v} for k, v in points.items()}, "slope": slope}

    res = {
        "sweeps": {
            "liquid tick / particles in flight": sweep(1.3, {"20000": 5.0}),
            "liquid tick / containers": sweep(1.0, {"8": 1.0}),
        }
    }
    assert scale.misses(res) == [
        "liquid tick / particles in flight: growth exponent 1.30 > 1.1",
        "liquid tick / particles in flight: 5.00 ms at 20000 > 4.0 ms",
    ]
    res["sweeps"]["liquid tick / particles in flight"] = sweep(0.9, {"20000": 3.0})
    assert scale.misses(res) == []


def test_a_fan_out_delivers_every_message_to_every_subscriber_and_measures_the_hub():
    from liquidlab.tools.bench.graph import fan_out

    point = fan_out(3, 200, 0.002)
    assert point["received_min"] == 200
    assert 0 < point["p25"] <= point["p50"] <= point["p75"] < 100  # ms, one way
    assert point["hub_cpu_ms_per_message"] > 0
