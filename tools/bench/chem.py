"""Benchmark of the chemistry on the colour grids: its cost per tick against its error.

The titration scene (``launch/scenes/titration.toml``) through the lab's scripted demo
(``nodes/script/scripts/demo.toml``: fill the cup with base under the tap, pour it into the
acid, dip it): the liquid model's ticks, done before timing, fed to a colour model with the
scene's books (``Contents``) as the colour node feeds them. Each tick builds what a renderer
is sent (the surface and DCS images of both containers), and the chemistry in it (speciation
and colour of the cells that moved, ``CellChemistry.colours_of``) is timed, per setting of the
Newton tolerance and of when a cell is solved again (``ph_resolve``: its pH moved that far to
first order; ``resolve``: a solute moved that far), with the solutes-only rule beside them: per
tick its median, mean (with the spikes of a pour) and p99, the settings taking each tick in
turn (interleaved, so that they meet the same machine). The error: on every tenth tick, the
largest pH and colour difference of any wet surface cell from the exact answer for what it
holds (Newton to 1e-13, every cell solved).
A tick at rest (nothing moved since the last images) is counted too: its chemistry calls.
The Pareto front is over the mean and both errors (a setting is only as good as the colour it
shows), means within `TIME_RESOLUTION` of each other tying.

``run(out_dir, quick)`` writes ``chem.json``; ``table(results)`` renders it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from liquidlab.nodes.chem.cells import PH_RESOLVE, RESOLVE, TOL, CellChemistry
from liquidlab.nodes.chem.contents import Contents
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.stepper import ColourStepper
from liquidlab.tools.bench import case, describe, pareto, write
from liquidlab.tools.bench.colour import EYE, SCENES, demo_frames

SCENE = SCENES / "titration.toml"
SETTINGS = (  # (Newton tolerance, resolve, ph_resolve): the exact solve, each knob alone from the default
    (1e-12, 0.0, 0.0),
    (TOL, RESOLVE, PH_RESOLVE),
    (1e-2, RESOLVE, PH_RESOLVE),
    (3e-2, RESOLVE, PH_RESOLVE),
    (TOL, 1e-3, PH_RESOLVE),
    (TOL, RESOLVE, 1e-3),
    (TOL, RESOLVE, 1e-2),
    (TOL, 1e-6, np.inf),  # the solutes alone decide
)
TARGET_MS = 1.0
#: means closer than this (relative) tie on the Pareto front: two interleaved runs of the same
#: settings ranked settings 2 % apart differently
TIME_RESOLUTION = 0.05
CHECK_EVERY = 10  # ticks between error checks


class _Timed:
    """``CellChemistry.colours_of`` (what ``colours`` calls too) with its wall time added up
    (the bench's only instrument)."""

    def __init__(self, chem: CellChemistry) -> None:
        self.chem, self.colours_of, self.ms, self.calls = chem, chem.colours_of, 0.0, 0
        chem.colours_of = self  # type: ignore[method-assign]

    def __call__(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return self.colours_of(*args, **kwargs)
        finally:
            self.ms += 1e3 * (time.perf_counter() - t)
            self.calls += 1


def _images(model: ColourModel) -> None:
    for name in ("tank", "cup"):
        model.surface(name)
        model.side(name)


def _errors(model: ColourModel, exact: CellChemistry) -> tuple[float, float]:
    """(max |pH - exact|, max colour difference in 1/255) over both containers' wet surface cells."""
    ph_error = colour_error = 0.0
    for name in ("tank", "cup"):
        field, image = model.fields(name)["surface"], model.surface(name)
        if field is None or image is None:
            continue
        wet, carried = field.carried(0)
        if not wet.any():
            continue
        rgba, ph = exact.colours(carried)
        held = model.ph(name)
        assert held is not None  # a scene with solutions, placed
        ph_error = max(ph_error, float(np.abs(held[wet] - ph).max()))
        colour_error = max(colour_error, 255 * float(np.abs(image.rgba[wet] - rgba.astype(np.float32)).max()))
    return ph_error, colour_error


class _Setting:
    """The demo through a colour model whose chemistry has ``tol``, ``resolve`` and
    ``ph_resolve``, a tick at a time (see :func:`replay`)."""

    def __init__(self, scene, tol: float, resolve: float, ph_resolve: float) -> None:
        self.tol, self.resolve, self.ph_resolve = tol, resolve, ph_resolve
        self.model = ColourModel(scene)
        self.model.chem = CellChemistry(scene, tol=tol, resolve=resolve, ph_resolve=ph_resolve)
        self.model.set_view(np.array(EYE))
        self.stepper = ColourStepper(self.model, Contents(scene))
        self.timer = _Timed(self.model.chem)
        self.ms: list[float] = []
        self.rows: list[int] = []
        self.errors = np.zeros(2)  # max pH, colour (1/255) error so far

    def tick(self, i: int, events, states, exact: CellChemistry) -> None:
        chem = self.model.chem
        assert chem is not None  # made in __init__
        self.stepper.add_inflow(states.tick, events)
        self.stepper.step({c.name: c for c in states.containers}, states.tick)
        before_ms, before_rows = self.timer.ms, chem.rows_solved
        _images(self.model)
        self.ms.append(self.timer.ms - before_ms)
        self.rows.append(chem.rows_solved - before_rows)
        if i % CHECK_EVERY == 0:
            self.errors = np.maximum(self.errors, _errors(self.model, exact))

    def result(self) -> dict:
        calls = self.timer.calls
        _images(self.model)  # a tick at rest: nothing moved since the last images
        return {
            "tol": self.tol,
            "resolve": self.resolve,
            "ph_resolve": self.ph_resolve,
            "ms": describe(self.ms, "p50", "p99", "max", "mean"),
            "cells_solved": describe(self.rows, "p50", "max"),
            "max_error_ph": float(self.errors[0]),
            "max_error_255": float(self.errors[1]),
            "calls_at_rest": self.timer.calls - calls,
        }


def replay(scene, frames, settings) -> list[dict]:
    """The demo through one colour model per setting ``(tol, resolve, ph_resolve)``, every
    setting taking each tick in turn, so that all of them meet the same machine: on this
    shared VM its speed drifts by tens of percent within minutes, more than the settings
    differ."""
    runs = [_Setting(scene, *setting) for setting in settings]
    exact = CellChemistry(scene, tol=1e-13, resolve=0.0, ph_resolve=0.0)
    for i, (events, states) in enumerate(frames):
        for run in runs:
            run.tick(i, events, states, exact)
    return [run.result() for run in runs]


def run(out_dir: Path, quick: bool = False) -> dict:
    """Run the suite; write chem.json into ``out_dir``."""
    scene, frames = demo_frames(quick, SCENE)
    rows = case(f"{len(SETTINGS)} settings, interleaved tick by tick", replay, scene, frames, SETTINGS)
    for i in pareto([(r["ms"]["mean"], r["max_error_ph"], r["max_error_255"]) for r in rows], TIME_RESOLUTION):
        rows[i]["pareto"] = True
    out = {
        "suite": "chem",
        "quick": quick,
        "target_ms": TARGET_MS,
        "ticks": len(frames),
        "default": [TOL, RESOLVE, PH_RESOLVE],
        "time_resolution": TIME_RESOLUTION,
    }
    return write(out_dir, "chem", out | {"rows": rows})


def table(r: dict) -> str:
    """The results as a Markdown table."""
    lines = [
        f"Chemistry per tick of the titration demo ({r['ticks']} ticks); target ≤ {r['target_ms']:g} ms",
        "",
        "| Newton tol (pH) | resolve | pH resolve | p50 / mean / p99 (ms) | cells solved p50 / max | max pH error | "
        f"max colour error (/255) | at rest | Pareto (mean within {r.get('time_resolution', 0):.0%}, pH and colour "
        "error) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in r["rows"]:
        default = " (default)" if _setting(row) == r["default"] else ""
        ms, cells = row["ms"], row["cells_solved"]
        lines.append(
            f"| {row['tol']:g}{default} | {row['resolve']:g} | {row['ph_resolve']:g} | "
            f"{ms['p50']:.2f} / {ms['mean']:.2f} / {ms['p99']:.1f} | "
            f"{cells['p50']:.0f} / {cells['max']:.0f} | {row['max_error_ph']:.1e} | {row['max_error_255']:.2f} | "
            f"{row['calls_at_rest']} calls | {'yes' if row.get('pareto') else ''} |"
        )
    return "\n".join(lines)


def misses(r: dict) -> list[str]:
    """The targets the default setting missed, each said with its figure."""
    default = next(row for row in r["rows"] if _setting(row) == r["default"])
    ms = default["ms"]["p50"]
    out = [f"chemistry per tick p50 {ms:.2f} ms > {r['target_ms']:g} ms"] if ms > r["target_ms"] else []
    return out + (
        [f"a tick at rest called the chemistry {default['calls_at_rest']} times"] if default["calls_at_rest"] else []
    )


def _setting(row: dict) -> list[float]:
    return [row["tol"], row["resolve"], row["ph_resolve"]]
