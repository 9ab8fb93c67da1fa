"""`liquidlab msg show TYPE`: a type's fields and an example (or its JSON Schema with --json)."""

import json

from liquidlab.messages import lookup

from ..common import err, out, to_json

NAME = "msg show"
HELP = "show a message type's fields, an example for `topic pub`, or its JSON Schema"


def add_arguments(parser):
    parser.add_argument("type")
    parser.add_argument("--json", action="store_true", help="print the JSON Schema")


def main(args) -> int:
    try:
        cls = lookup(args.type)
    except KeyError as exc:
        err(f"msg show: {exc.args[0]}")
        return 2
    if args.json:
        out(json.dumps(cls.json_schema(), indent=2))
        return 0
    out(f"{cls.TYPE} (version {cls.VERSION}): {(cls.__doc__ or '').strip()}")
    for name, schema in cls.json_schema()["properties"].items():
        out(f"  {name}: {json.dumps(schema)}")
    example = {k: v for k, v in cls.example().items() if k != "header"}
    out(f"example for `topic pub`: '{to_json(example)}'")
    return 0
