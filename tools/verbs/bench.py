"""`liquidlab bench [SUITE ...] -o DIR`: benchmarks (not tests): tables, JSON and plots."""

from __future__ import annotations

import importlib
import json
import platform
import time
from pathlib import Path

from liquidlab.nodes.runtime.memory import keep_freed_memory

from ..common import err, out

NAME = "bench"
HELP = "run benchmark suites and write JSON, tables and plots; say each missed target (--check: exit 1 on one)"

SUITES = ("graph", "liquid", "colour", "render", "input", "record", "lab", "chem", "scale")


def add_arguments(parser):
    parser.add_argument("suites", nargs="*", default=["all"], help=f"all, or any of: {', '.join(SUITES)}")
    parser.add_argument("-o", "--out", type=Path, default=Path("bench-out"), help="output directory")
    parser.add_argument("--quick", action="store_true", help="short runs (noisier)")
    parser.add_argument(
        "--uncapped",
        action="store_true",
        help="lab: the whole lab with the renderer uncapped, mouse and tracker, against the thesis's table 4.1",
    )
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if a suite missed a target (suites that name their misses)"
    )


def main(args) -> int:
    chosen = list(SUITES) if "all" in args.suites else args.suites
    unknown = [s for s in chosen if s not in SUITES]
    if unknown:
        err(f"bench: unknown suite {unknown[0]!r} (known: {', '.join(SUITES)})")
        return 2
    if args.uncapped and "lab" not in chosen:
        err("bench: --uncapped is an option of the lab suite, which was not chosen")
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    keep_freed_memory()  # as every node's process does: the models are timed as they run there
    machine = {
        "machine": platform.machine(),
        "processor": platform.processor(),
        "python": platform.python_version(),
        "cpus": __import__("os").cpu_count(),
    }
    summary = {"machine": machine}
    status = 0
    for suite in chosen:
        try:
            name = "table41" if suite == "lab" and args.uncapped else suite
            module = importlib.import_module(f"liquidlab.tools.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"liquidlab.tools.bench.{name}":
                raise
            err(f"bench: suite {suite!r} is not available yet")
            status = 1
            continue
        out(f"## {suite}")
        err(f"bench: running {suite}{' (quick)' if args.quick else ''} ...")
        started = time.monotonic()
        results = module.run(args.out, quick=args.quick)
        err(f"bench: {suite} done in {time.monotonic() - started:.0f} s")
        summary[suite] = results
        out(module.table(results))
        misses = module.misses(results) if hasattr(module, "misses") else []
        for miss in misses:
            out(f"missed: {suite}: {miss}")
        if misses and args.check:
            status = 1
        out("")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    out(f"results in {args.out}")
    return status
