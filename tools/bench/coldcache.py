"""What the node API's steps for the bench's 1 KB message cost warm, and with caches swept.

A node that sleeps between messages wakes for each one with its caches and branch predictors
cold: the other processes of the graph ran on its core meanwhile. Timed back to back, encoding
and decoding the message take a few µs; in a woken node, several times that. This times each
step both ways, in one process, so the factor between them is measured rather than assumed.

"Swept": before each timed call, a pass over SWEEP_BYTES of memory (ten times the L1 data cache
of this VM's cores, a quarter of their L2) and a little varied Python work (what another
process's interpreter leaves in the instruction cache). At 512 KiB, on the otherwise idle VM,
the payload decode came out at the cost timed inside a woken receiver of `bench graph` beside a
busy core (28-38 against 29-33 µs, README): the sweep is calibrated on that, and is not meant as
a model of any other machine.
"""

from __future__ import annotations

import json
import random
import time
import timeit

import numpy as np

SWEEP_BYTES = 512 * 1024
COLD_CALLS = 600  # per step, the steps taken in turn
WARM_CALLS, WARM_REPEATS = 2000, 7
TIMING = "an empty call (the timing's own cost)"


class Sweep:
    """Leaves the caches as another process's work would."""

    def __init__(self, seed: int = 0):
        rng = random.Random(seed)
        self._memory = bytearray(SWEEP_BYTES)
        self._records = [
            {"a": rng.random(), "b": [rng.randrange(100) for _ in range(20)], "c": "x" * rng.randrange(1, 30)}
            for _ in range(400)
        ]
        self._floats = np.random.default_rng(seed).random(2000)

    def __call__(self) -> None:
        memory = self._memory
        for i in range(0, len(memory), 64):  # one write per cache line
            memory[i] = (memory[i] + 1) & 0xFF
        json.loads(json.dumps(self._records))
        sorted(self._records, key=lambda r: r["a"])
        np.sort(self._floats)


def steps() -> dict:
    """The node API's steps for the bench's 1 KB message (`graph._node_sender`: Particles of
    37 points), and the raw receiver's one step for comparison: each a call of no arguments."""
    from liquidlab.messages import Particles, codec

    pos, col = np.zeros((37, 3), np.float32), np.zeros((37, 4), np.float32)
    msg = Particles(positions=pos, colours=col)
    frames = [bytes(f) for f in codec.encode("/bench/data", msg, "bench_tx", 1, time.time_ns())]
    envelope = codec.parse_envelope(frames)
    known: dict = {}
    head = codec.topic_frame("/bench/data")
    stamp = time.monotonic_ns().to_bytes(8, "little")
    return {
        "encode": lambda: codec.encode_with_head(head, msg, "bench_tx", 1, 0),  # a Publisher writes it out
        "envelope": lambda: codec.parse_envelope(frames, "/bench/data"),
        "payload": lambda: codec.decode_payload(envelope, frames, Particles, known),
        "raw stamp": lambda: int.from_bytes(stamp, "little"),
        TIMING: lambda: None,
    }


def run(quick: bool = False) -> dict:
    """{step: {"warm_us": median of repeats, "cold_us": {"median", "p10", "p90"}}} (µs a call)."""
    todo = steps()
    cold = _swept(todo, COLD_CALLS // 4 if quick else COLD_CALLS)
    number = WARM_CALLS // 10 if quick else WARM_CALLS
    return {
        name: {
            "warm_us": float(np.median(timeit.repeat(call, number=number, repeat=WARM_REPEATS))) / number * 1e6,
            "cold_us": {
                "median": float(np.median(cold[name])),
                "p10": float(np.percentile(cold[name], 10)),
                "p90": float(np.percentile(cold[name], 90)),
            },
        }
        for name, call in todo.items()
    }


def _swept(todo: dict, calls: int) -> dict[str, list[float]]:
    """µs of each of `calls` calls per step, each after a sweep, the steps taken in turn (so
    that the machine's moments fall on all alike)."""
    sweep, clock = Sweep(), time.perf_counter_ns
    cold: dict[str, list[float]] = {name: [] for name in todo}
    for _ in range(calls):
        for name, call in todo.items():
            sweep()
            t0 = clock()
            call()
            cold[name].append((clock() - t0) / 1e3)
    return cold


def table(costs: dict) -> str:
    """Markdown rows: each step warm and swept, and the factor between them."""
    rows = [
        "| step (1 KB message) | warm (µs) | caches swept, median (p10–p90) (µs) | swept / warm |",
        "|---|---|---|---|",
    ]
    for name, c in costs.items():
        cold = c["cold_us"]
        factor = "" if name == TIMING else f"×{cold['median'] / c['warm_us']:.0f}"
        rows.append(
            f"| {name} | {c['warm_us']:.2f} | {cold['median']:.1f} ({cold['p10']:.1f}–{cold['p90']:.1f}) | {factor} |"
        )
    return "\n".join(rows)
