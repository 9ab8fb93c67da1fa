"""`liquidlab topic list`: topics with publishers or subscribers in the graph (from the registry)."""

from liquidlab.nodes.runtime import client

from ..common import out, to_json

NAME = "topic list"
HELP = "list the topics of the graph"


def add_arguments(parser):
    parser.add_argument("-t", "--show-types", action="store_true", help="show each topic's message type")
    parser.add_argument("-v", "--verbose", action="store_true", help="show publisher and subscriber counts")
    parser.add_argument("--json", action="store_true", help="print JSON")


def main(args) -> int:
    rows = [
        {"topic": t, "type": e["type"], "publishers": len(e["publishers"]), "subscribers": len(e["subscribers"])}
        for t, e in sorted(client.topic_table(client.query("nodes")).items())
    ]
    if args.json:
        out(to_json(rows))
        return 0
    for row in rows:
        line = row["topic"] + (f" [{row['type']}]" if args.show_types else "")
        if args.verbose:
            line += f" {row['publishers']} publisher(s), {row['subscribers']} subscriber(s)"
        out(line)
    return 0
