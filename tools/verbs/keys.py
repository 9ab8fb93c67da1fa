"""`liquidlab keys DIR`: the CURVE keys a graph needs for its hub to listen beyond loopback."""

from pathlib import Path

from liquidlab.nodes.runtime import keys

from ..common import out, to_json

NAME = "keys"
HELP = "make (or complete) a folder of CURVE keys for a tcp graph; keys already there are kept"


def add_arguments(parser):
    parser.add_argument("folder", type=Path, help="the key folder (created with mode 0700)")
    parser.add_argument(
        "--client",
        metavar="NAME",
        help="also a key folder of one machine's own, FOLDER/clients/NAME, to copy there "
        "(revoke it by deleting FOLDER/authorized/NAME.key and restarting the hub)",
    )
    parser.add_argument("--json", action="store_true", help="print the files written as JSON")


def main(args) -> int:
    made = keys.create(args.folder, args.client)
    if args.json:
        out(to_json({"folder": str(args.folder), "written": [str(p) for p in made]}))
        return 0
    for path in made:
        out(f"wrote {path}")
    out(
        f"{len(made)} files written in {args.folder}. Give every process of the graph "
        f"{keys.KEYS_ENV}={args.folder}; a machine without the hub needs only hub.key and node.key_secret"
        + (f", or the folder {args.folder / 'clients' / args.client} as its {keys.KEYS_ENV}." if args.client else ".")
    )
    return 0
