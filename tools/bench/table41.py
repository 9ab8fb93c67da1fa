"""`liquidlab bench lab --uncapped`: the whole lab against the thesis's table 4.1.

The thesis measured the frame rate of its whole system, moved with the mouse and with the
motion sensor, in three configurations: wire (containers as wireframes, colour on the surface
only), glass (transparent glass) and full (colour on the sides too). Here each row is the real
`liquidlab launch lab` (hub, liquid, colour, render headless at 1280x720, the input node) with
the renderer uncapped (`fps:=1000`: a frame starts as soon as the last one is done) and drawing
every frame, as the thesis's loop did (`redraw:=true`: the lab draws a frame only when its
state changed, at most the simulation's 120 Hz):

- mouse: the mouse node, fed a left-button drag on `/render/pointer` at 60 Hz as the window
  sends one while the user moves the cup;
- tracker: the tracker node on an ISOTRAK II emulator (a pty) streaming at its continuous rate
  along its `demo` path (a hand lifting the cup, tilting it to pour, setting it down).

The frame rate is `/render/frame` messages per second, a median over slices with their min-max,
and its ratio to the thesis's figure.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from liquidlab.tools.bench import case, median_range, wait_until, write
from liquidlab.tools.bench.input import DEVICE_RATE_HZ
from liquidlab.tools.bench.lab import SETTLE_S, Lab, Probe, publish_count, sample, summarise

SCENE = "launch/scenes/lab.toml"
CONFIGS = ("wire", "glass", "full")
SEED_FPS = {  # the thesis's table 4.1
    "mouse": {"wire": 160, "glass": 135, "full": 65},
    "tracker": {"wire": 30, "glass": 30, "full": 23},  # paced there by the sensor's updates
}
TARGET_RATIO = 1.5  # over the thesis's mouse figures, in every configuration and with either input
UNCAPPED_FPS = "1000"
DRAG_HZ = 60.0
DRAG_PX = 150.0  # the drag's half-width: the cup sweeps 0.3 m at the default 1 mm per px


@contextlib.contextmanager
def emulator(rate_hz: float) -> Iterator[str]:
    """An ISOTRAK II emulator process streaming its `demo` path at `rate_hz`; yields its serial
    device path."""
    folder = Path(tempfile.mkdtemp(prefix="liquidlab-bench-table41-"))
    link = folder / "tty"
    code = (
        "from liquidlab.tools.bench.input import _emulate; "
        f"_emulate({str(link)!r}, {rate_hz!r}, 3600.0, {str(folder / 'sent.json')!r}, 'demo')"
    )
    child = subprocess.Popen([sys.executable, "-c", code])
    try:
        wait_until(link.exists, 10, "the emulator made no pty")
        yield str(link)
    finally:
        child.kill()
        child.wait(timeout=5)
        shutil.rmtree(folder, ignore_errors=True)


def _drag(probe: Probe) -> None:
    """A timer on the probe: the pointer swept left and right with the left button held."""
    from liquidlab.messages import Pointer, topics

    publisher = probe.node.publisher(topics.POINTER)
    period = 1.0 / DRAG_HZ
    step = [0]

    def send() -> None:
        step[0] += 1
        x = 640.0 + DRAG_PX * math.sin(2 * math.pi * step[0] * period / 2.0)  # a 2 s sweep
        publisher.publish(Pointer(x=x, y=360.0, buttons=1))

    probe.node.timer(period, send)


def measure_row(input_node: str, config: str, slices: int, slice_s: float, args: tuple[str, ...] = ()) -> dict:
    """One row's lab, settled, sampled over `slices` slices of `slice_s` each; `args`: more
    launch arguments (``name:=value``)."""
    with contextlib.ExitStack() as stack:
        extra = [f"config:={config}", f"fps:={UNCAPPED_FPS}", "redraw:=true", *args]
        if input_node == "tracker":
            extra.append(f"port:={stack.enter_context(emulator(DEVICE_RATE_HZ))}")
        lab = stack.enter_context(Lab(SCENE, input_node, "headless", tuple(extra)))
        probe = Probe(lab)
        stack.callback(probe.close)
        if input_node == "mouse":
            _drag(probe)
        probe.node.spin(SETTLE_S)
        row = summarise(sample(lab, probe, slices, slice_s), slice_s)
        return row | {"input_poses": publish_count(lab.nodes().get(input_node, {}), "/input/pose")}


def run(out_dir: Path, quick: bool = False) -> dict:
    """Every row, one after the other; writes lab_uncapped.json into `out_dir`."""
    slices, slice_s = (3, 1.0) if quick else (8, 1.0)
    rows = {}
    for input_node in SEED_FPS:
        for config in CONFIGS:
            rows[f"{input_node} {config}"] = case(
                f"{input_node}, {config}", measure_row, input_node, config, slices, slice_s
            )
    results = {"suite": "lab_uncapped", "quick": quick, "resolution": [1280, 720], "seed_fps": SEED_FPS}
    return write(out_dir, "lab_uncapped", results | {"target_ratio": TARGET_RATIO, "rows": rows})


def ratio(results: dict, input_node: str, config: str, seed_input: str = "mouse") -> float | None:
    """The row's median fps over the thesis's figure for that configuration with `seed_input`."""
    fps = results["rows"][f"{input_node} {config}"]["frame_fps"]
    return fps["median"] / results["seed_fps"][seed_input][config] if fps else None


def misses(results: dict) -> list[str]:
    """Every row below ×`TARGET_RATIO` of the thesis's mouse figure, said with its figures."""
    out = []
    for input_node in results["seed_fps"]:
        for config in CONFIGS:
            r = ratio(results, input_node, config)
            if r is None or r < results["target_ratio"]:
                seed = results["seed_fps"]["mouse"][config]
                shown = "no frames" if r is None else f"{r * seed:.0f} fps = ×{r:.2f}"
                out.append(f"{input_node} {config}: {shown} of the thesis's {seed} fps < ×{results['target_ratio']:g}")
    return out


def table(results: dict) -> str:
    """Rows as the thesis's table 4.1 (inputs by configurations), then the costs behind them."""
    head = "| fps at 1280×720, uncapped (× the thesis's same cell) | " + " | ".join(CONFIGS) + " |"
    lines = [head, "|---" * (len(CONFIGS) + 1) + "|"]
    for input_node, seed in results["seed_fps"].items():
        cells = []
        for config in CONFIGS:
            row, r = results["rows"][f"{input_node} {config}"], ratio(results, input_node, config, input_node)
            shown = f"×{r:.2f}" if r is not None else "–"
            cells.append(f"{median_range(row['frame_fps'], 0)} ({shown} of {seed[config]})")
        lines.append(f"| {input_node} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| row | render % core | liquid tick p50 (ms) | colour tick p50 (ms) | machine cores |",
        "|---|---|---|---|---|",
    ]
    for name, row in results["rows"].items():
        ticks = row["tick_ms_p50"]
        lines.append(
            f"| {name} | {median_range(row['cpu_pct'].get('render'), 0)} | {median_range(ticks['liquid'], 2)} "
            f"| {median_range(ticks['colour'], 2)} | {median_range(row['machine_cores'], 2)} |"
        )
    return "\n".join(lines)
