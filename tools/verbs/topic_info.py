"""`liquidlab topic info TOPIC`: the topic's type, its publishers and subscribers (-v: every counter)."""

from liquidlab.nodes.runtime import client

from ..common import err, out, to_json

NAME = "topic info"
HELP = "show a topic's type, publishers and subscribers (with -v: loss, rejection and drop counters)"


def add_arguments(parser):
    parser.add_argument("topic")
    parser.add_argument("-v", "--verbose", action="store_true", help="every endpoint with its counters")
    parser.add_argument("--json", action="store_true", help="print JSON")


def main(args) -> int:
    entry = client.topic_table(client.query("nodes")).get(args.topic)
    if entry is None:
        err(f"topic info: no publisher or subscriber of {args.topic!r} in the graph")
        return 2
    if args.json:
        out(to_json({"topic": args.topic, **entry}))
        return 0
    out(f"Type: {entry['type']}")
    out(f"Publisher count: {len(entry['publishers'])}")
    out(f"Subscription count: {len(entry['subscribers'])}")
    if args.verbose:
        for p in entry["publishers"]:
            out(
                f"  publisher {p['node']} (pid {p['pid']}): {p['count']} messages, {p['bytes']} B, "
                f"seq {p['seq']}" + (", latched" if p["latched"] else "")
            )
        for s in entry["subscribers"]:
            out(
                f"  subscriber {s['node']} (pid {s['pid']}) policy {s['policy']}: received {s['received']}, "
                f"delivered {s['delivered']}, lost (gaps) {s['gaps']}, rejected {s['rejected']}, "
                f"dropped by policy {s['dropped']}, duplicates {s['duplicates']}, "
                f"callback errors {s['callback_errors']}"
                + (f", last rejection: {s['last_reason']}" if s["last_reason"] else "")
            )
    return 0
