"""The `liquidlab` command: a table of verbs, one module each, and the one place errors become exit codes.

Each verb module has ``NAME`` ("topic echo"), ``HELP`` (one line), ``add_arguments(parser)`` and
``main(args) -> int``. Verb modules keep heavy imports (GL, pyvista) inside ``main``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from types import ModuleType

from liquidlab.nodes.runtime.errors import GraphConfigError

from .status import ExitStatus

#: Verb name -> module (under liquidlab.tools.verbs).
VERBS: dict[str, str] = {
    "run": "run",
    "launch": "launch",
    "topic list": "topic_list",
    "topic echo": "topic_echo",
    "topic hz": "topic_hz",
    "topic bw": "topic_bw",
    "topic delay": "topic_delay",
    "topic info": "topic_info",
    "topic pub": "topic_pub",
    "node list": "node_list",
    "node info": "node_info",
    "msg list": "msg_list",
    "msg show": "msg_show",
    "record": "record",
    "play": "play",
    "info": "info",
    "analyze": "analyze",
    "bench": "bench",
    "tracker emulate": "tracker_emulate",
    "keys": "keys",
}


def _available() -> dict[str, ModuleType]:
    modules = {}
    for name, module in VERBS.items():
        try:
            modules[name] = importlib.import_module(f"liquidlab.tools.verbs.{module}")
        except ModuleNotFoundError as exc:
            if exc.name != f"liquidlab.tools.verbs.{module}":
                raise
    return modules


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="liquidlab", description="A virtual liquid lab on a ZeroMQ node graph.")
    parser.add_argument("--traceback", action="store_true", help="show the traceback of an error")
    nouns = parser.add_subparsers(dest="noun", metavar="VERB", required=True)
    groups: dict[str, argparse._SubParsersAction] = {}
    for name, module in _available().items():
        noun, _, verb = name.partition(" ")
        if not verb:
            sub = nouns.add_parser(noun, help=module.HELP, description=module.HELP)
        else:
            if noun not in groups:
                group = nouns.add_parser(noun, help=f"{noun} commands")
                groups[noun] = group.add_subparsers(dest="verb", metavar="VERB", required=True)
            sub = groups[noun].add_parser(verb, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(_main=module.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._main(args))
    except KeyboardInterrupt:
        return ExitStatus.CTRL_C
    except BrokenPipeError:
        return ExitStatus.SUCCESS
    except GraphConfigError as exc:  # a bad $LIQUIDLAB_GRAPH, $LIQUIDLAB_HUB or key: an input error
        print(f"liquidlab: error: {exc}", file=sys.stderr)
        return ExitStatus.USAGE
    except Exception as exc:  # the one place an unexpected error becomes a message and an exit code
        if args.traceback:
            raise
        print(f"liquidlab: error: {exc}", file=sys.stderr)
        return ExitStatus.ERROR
    finally:
        if "zmq" in sys.modules:  # a verb that used the graph: what it queued leaves first
            from liquidlab.nodes.runtime.run import release_context

            release_context()


if __name__ == "__main__":
    sys.exit(main())
