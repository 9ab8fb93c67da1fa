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
    parser.add_argument("--name", help="instance name (default: the kind)")
    parser.add_argument("--param", "-p", action="append", default=[], metavar="KEY=VALUE", help="set a parameter")
    parser.add_argument("--remap", "-r", action="append", default=[], metavar="FROM:=TO", help="rename a topic")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")


def main(args) -> int:
    name = args.name or args.node
    try:
        params = parse_assignments(name, args.param)
        remap = dict(_remap(r) for r in args.remap)
        if args.node == "hub":
            values = resolve("hub", HUB_PARAMETERS, params)
            run.setup_logging(values.log_level)
            if values.record:
                from liquidlab.tools.recording import inhub

                return inhub.main(
                    values.record, values.record_topics, values.record_exclude, idle_exit_s=values.idle_exit
                )
            return hub.main(idle_exit_s=values.idle_exit)
        cls = run.node_class(args.node)
    except (ParamError, GraphConfigError, KeyError, ValueError) as exc:  # a hub that cannot listen included
        print(f"liquidlab run: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return 2
    return run.run_node(cls, args.name, params, remap, args.duration)


def _remap(text: str) -> tuple[str, str]:
    source, sep, target = text.partition(":=")
    if not sep or not source or not target:
        raise ValueError(f"--remap {text!r}: expected FROM:=TO")
    return source, target
