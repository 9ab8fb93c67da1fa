"""`bench chem`'s workload: the titration demo through the colour model, its chemistry timed and
checked against the exact solve of every cell."""

from __future__ import annotations

import pytest

from liquidlab.tools.bench import chem, pareto
from liquidlab.tools.bench.colour import demo_frames


@pytest.fixture(scope="module")
def frames():
    return demo_frames(True, chem.SCENE, seconds=1.5)  # the cup filling under the tap


def test_the_exact_setting_has_no_error_and_a_tick_at_rest_costs_nothing(frames):
    scene, ticks = frames
    exact, default = chem.replay(scene, ticks, [(1e-12, 0.0, 0.0), chem.SETTINGS[1]])
    assert exact["max_error_ph"] < 1e-9 and exact["max_error_255"] < 0.01
    assert exact["cells_solved"]["max"] > 1000, "the first images solve every wet cell"
    assert exact["calls_at_rest"] == 0 == default["calls_at_rest"]
    assert default["max_error_ph"] <= 1.1 * chem.PH_RESOLVE


def test_pareto_keeps_the_points_that_no_other_beats_in_every_coordinate():
    points = [(1.0, 1e-3, 0.01), (1.0, 1e-3, 0.18), (0.9, 1e-2, 0.1), (2.0, 1e-12, 0.0), (2.0, 1e-3, 0.01)]
    assert pareto(points) == [0, 2, 3]
    assert pareto([(t, e) for t, e, _ in points]) == [0, 1, 2, 3]  # the first two tie: neither beats the other
    close = [(1.0, 1e-3), (0.97, 1e-3), (0.5, 1e-2)]
    assert pareto(close) == [1, 2]
    assert pareto(close, resolution=0.05) == [0, 1, 2], "3 % faster is within the noise: a tie"
    assert pareto([(1.0, 1e-3), (0.9, 1e-3)], resolution=0.05) == [1], "10 % faster beats it"


def test_the_table_has_a_row_per_setting_and_marks_the_default():
    row = {
        "tol": 1e-6,
        "resolve": 1e-5,
        "ph_resolve": 1e-3,
        "ms": {"p50": 0.5, "mean": 0.8, "p99": 9.0},
        "cells_solved": {"p50": 2, "max": 30},
    }
    row |= {"max_error_ph": 1e-4, "max_error_255": 0.0, "calls_at_rest": 0, "pareto": True}
    text = chem.table({"ticks": 10, "target_ms": 1.0, "default": [1e-6, 1e-5, 1e-3], "rows": [row]})
    assert "| 1e-06 (default) | 1e-05 | 0.001 | 0.50 / 0.80 / 9.0 | 2 / 30 | 1.0e-04 | 0.00 | 0 calls | yes |" in text


def test_misses_say_the_default_settings_figure_against_the_target():
    row = {"tol": 1e-3, "resolve": 1e-6, "ph_resolve": 1e-3, "ms": {"p50": 4.5}, "calls_at_rest": 0}
    results = {"target_ms": 1.0, "default": [1e-3, 1e-6, 1e-3], "rows": [row]}
    assert chem.misses(results) == ["chemistry per tick p50 4.50 ms > 1 ms"]
    row["ms"]["p50"] = 0.5
    assert chem.misses(results) == []
