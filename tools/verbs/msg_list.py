"""`liquidlab msg list`: every registered message type."""

from liquidlab.messages import REGISTRY

from ..common import out, to_json

NAME = "msg list"
HELP = "list the message types"


def add_arguments(parser):
    parser.add_argument("--json", action="store_true", help="print JSON")


def main(args) -> int:
    names = sorted(REGISTRY)
    if args.json:
        out(to_json([{"type": n, "version": REGISTRY[n].VERSION} for n in names]))
    else:
        for n in names:
            out(n)
    return 0
