"""`bench liquid`'s run time against error: the figures it reports hold what the model promises."""

import numpy as np

from liquidlab.tools.bench import liquid_accuracy


def test_the_default_level_solve_is_within_its_tolerance_of_both_oracles():
    rows = liquid_accuracy.level_accuracy(quick=True)["solvers"]
    default = rows["newton rtol=1e-9 (default)"]
    assert default["hull_error_max"] <= 1.5e-9 and default["pyvista_error_max"] <= 1.5e-9
    assert rows["newton rtol=1e-12"]["hull_error_max"] <= 1e-13
    assert rows["newton rtol=1e-6"]["hull_error_max"] > default["hull_error_max"]


def test_flight_is_exact_for_gravity_and_landing_error_falls_with_the_tick_whatever_the_frames():
    flight = liquid_accuracy.flight_accuracy(quick=True)
    rows = list(flight["rows"].values())
    assert all(r["path_error_max_m"] <= 1e-11 for r in rows)  # Verlet: exact up to round-off
    landing = [r["landing_error_max_m"] for r in rows]
    assert landing[0] > landing[2] and max(landing) < 1e-3
    assert all(r["landed"] == rows[0]["landed"] for r in rows)
    # the floor removes a particle at the first tick below it: off its crossing by under a tick
    assert all(0 < r["floor_error_max_m"] <= np.hypot(1.0, 0.5) / r["rate_hz"] * (1 + 1e-9) for r in rows), rows
    assert rows[0]["floor_error_max_m"] > rows[-1]["floor_error_max_m"]
    patterns = flight["frame_patterns"]
    assert len(patterns) == 4 and all(p["ticks"] == 120 for p in patterns.values())
    assert all(p["max_difference_m"] == 0.0 for p in patterns.values()), patterns  # the same landings, bit for bit
