"""One arm of `bench graph --against`: a latency case of whichever liquidlab is first on sys.path.

Run as a script, `python ab_arm.py CASE N OFFSET_NS`, with the tree under test on PYTHONPATH
(graph_ab.py starts it): it starts the case's processes through that tree's own
`tools/bench/graph.py` (`_start_case`, `_transport`), says `ready` on stdout once its receiver
is up, reads the run's start (CLOCK_MONOTONIC ns) on stdin, and prints the receiver's report
as one JSON line, with the file its bench module came from (which tree really ran), the
case's process ids, and whether its node sender keeps to its turn (`graph._turn_wait`). Ended
early (SIGTERM, or stdin closed), it ends the case's processes first.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import shutil
import signal
import sys
import tempfile
from pathlib import Path

#: What a revision's bench must have for an arm to run it.
NEEDS = ("_start_case", "_transport", "INTERVAL_S")
#: Exit status of an arm whose revision lacks them.
TOO_OLD = 3


def main(case: str, n: int, offset_ns: int) -> int:
    try:
        from liquidlab.tools.bench import graph
    except ImportError as exc:
        print(f"has no tools/bench/graph.py to run ({exc})", file=sys.stderr)
        return TOO_OLD
    missing = [name for name in NEEDS if not hasattr(graph, name)]
    if missing:
        print(
            f"its tools/bench/graph.py has no {', '.join(missing)} (an older revision's bench cannot run as an arm)",
            file=sys.stderr,
        )
        return TOO_OLD
    ctx = mp.get_context("spawn")
    start, out, procs = ctx.Value("q", 0), ctx.Queue(), []
    directory = Path(tempfile.mkdtemp(prefix="liquidlab-ab-"))
    try:
        with graph._transport(case, directory):
            receiver_up = graph._start_case(
                ctx, case, directory, n, graph.INTERVAL_S, False, out, procs, slot=(start, offset_ns)
            )
        if not receiver_up.wait(10):
            print(f"the {case} case's receiver did not come up in 10 s", file=sys.stderr)
            return 1
        print("ready", flush=True)
        start.value = int(sys.stdin.readline())
        report = out.get(timeout=60)
        # From here on only the ending is left: graph_ab sends SIGTERM as soon as it has read the
        # report, and that must not cut the `finally` below short (a handler's SystemExit would).
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print(
            json.dumps(
                report
                | {
                    "bench_module": graph.__file__,
                    "pids": [p.pid for p in procs],
                    "turns_on_time": hasattr(graph, "_turn_wait"),
                }
            ),
            flush=True,
        )
        return 0
    finally:
        # Nor a second SIGTERM, after one has ended the arm early: a process left out would run
        # on (a hub until told, a sender for its HOLD_S).
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        for p in procs:
            p.terminate()
            p.join(5)
        shutil.rmtree(directory, ignore_errors=True)


if __name__ == "__main__":  # spawned children import this file again as __mp_main__
    # Python put this file's folder first on sys.path: its modules (graph.py, input.py, ...)
    # must not stand in for anything the tree under test imports, here or in the children.
    del sys.path[0]
    # SIGTERM (graph_ab's Arm.close) ends the arm through its `finally`, which ends the case's
    # processes: the default action would leave them running (a hub runs until told to stop).
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    sys.exit(main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3])))
