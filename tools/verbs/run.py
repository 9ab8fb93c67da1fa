"""`liquidlab run NODE`: run one node in the graph of $LIQUIDLAB_GRAPH (a hub is started if none runs)."""

from __future__ import annotations

import sys

from liquidlab.nodes.runtime import hub, run
from liquidlab.nodes.runtime.errors import GraphConfigError, ParamError
from liquidlab.nodes.runtime.params import Param, parse_assignments, resolve

NAME = "run"
HELP = "run one node in the graph (starts a hub if the graph has none)"

HUB_PARAMETERS = (
    Param("idle_exit", float, 0.0, "exit after this many seconds with no node (0: never)"),
    Param("record", str, "", "record every message from the hub's start to this MCAP file"),
    Param("record_topics", str, "", "with record: comma-separated topics or patterns (empty: all)"),
    Param("record_exclude", str, "", "with record: topics or patterns to leave out"),
)


def add_arguments(parser):
    parser.add_argument("node", help="node kind: hub, liquid, colour, render, tracker, mouse, replay, script, record")
    run.add_arguments(parser)


def main(args) -> int:
    if args.node != "hub":
        return run.run_args(args.node, args)
    try:
        values = resolve("hub", HUB_PARAMETERS, parse_assignments(args.name or "hub", args.param))
        run.setup_logging(values.log_level)
        if values.record:
            from liquidlab.tools.recording import inhub

            return inhub.main(values.record, values.record_topics, values.record_exclude, idle_exit_s=values.idle_exit)
        return hub.main(idle_exit_s=values.idle_exit)
    except (ParamError, GraphConfigError, ValueError) as exc:  # a hub that cannot listen included
        print(f"liquidlab run: {exc}", file=sys.stderr)
        return 2
