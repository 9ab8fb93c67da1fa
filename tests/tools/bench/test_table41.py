"""`bench lab --uncapped`: the lab against the thesis's table 4.1, its rows on the real lab."""

from __future__ import annotations

import pytest

from liquidlab.tools.bench import table41
from liquidlab.tools.cli import main

pytestmark = [pytest.mark.timeout(120), pytest.mark.gl]


def results(fps: dict[str, float]) -> dict:
    """A run's results with every row at the given median fps (row name -> fps)."""
    rows = {}
    for name, value in fps.items():
        spread = {"median": value, "min": value, "max": value}
        ticks = {"liquid": spread, "colour": spread}
        rows[name] = {"frame_fps": spread, "cpu_pct": {"render": spread}, "tick_ms_p50": ticks, "machine_cores": spread}
    return {"seed_fps": table41.SEED_FPS, "target_ratio": table41.TARGET_RATIO, "rows": rows}


def test_misses_name_each_cell_below_one_and_a_half_times_the_thesis_mouse_figure():
    fps = {f"{i} {c}": 1.5 * table41.SEED_FPS["mouse"][c] for i in table41.SEED_FPS for c in table41.CONFIGS}
    assert table41.misses(results(fps)) == []
    fps["tracker glass"] = 1.49 * 135  # the thesis's sensor row was 30 fps: the target is still the mouse's
    assert table41.misses(results(fps)) == ["tracker glass: 201 fps = ×1.49 of the thesis's 135 fps < ×1.5"]
    table = table41.table(results(fps))
    assert "| tracker | 240 (240–240) (×8.00 of 30) | 201 (201–201) (×6.71 of 30) |" in table


def test_uncapped_is_refused_without_the_lab_suite(capsys):
    assert main(["bench", "render", "--uncapped", "-o", "never-made"]) == 2
    assert "--uncapped" in capsys.readouterr().err


def test_a_mouse_row_drags_the_cup_and_draws_past_the_cap():
    # Small frames, so that a machine whose host takes its CPU (steal) still draws past the cap,
    # and three slices: a slice whose registry update came late (0 frames, then twice as many
    # in the next) is not the median.
    row = table41.measure_row("mouse", "wire", slices=3, slice_s=1.0, args=("width:=320", "height:=240"))
    assert row["input_poses"] > 30, "the drag on /render/pointer moved no cup"
    assert row["frame_fps"]["median"] > 61, row["frame_fps"]  # the node's default cap is 60
    assert set(row["cpu_pct"]) >= {"hub", "liquid", "colour", "render", "mouse"}


@pytest.mark.slow
def test_a_tracker_row_runs_the_tracker_node_on_the_emulator():
    row = table41.measure_row("tracker", "wire", slices=2, slice_s=1.0)
    assert row["input_poses"] > 60, "the emulator's stream moved no cup"
    assert row["frame_fps"]["median"] > 61, row["frame_fps"]
