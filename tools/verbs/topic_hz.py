"""`liquidlab topic hz TOPIC`: the publisher's rate, from sequence numbers and publish times."""

from ._watch import add_watch_arguments, watch

NAME = "topic hz"
HELP = "publish rate of a topic (from the publisher's sequence numbers and stamps; shows gaps)"


add_arguments = add_watch_arguments


def _line(s: dict) -> str:
    iv = s["interval_ms"]
    detail = f" min {iv['min']:.3f} ms max {iv['max']:.3f} ms std {iv['std']:.3f} ms" if iv["min"] is not None else ""
    return (
        f"average rate: {s['rate_hz']:.3f} Hz ({s['publishers']} publisher(s), {s['received']} received, "
        f"{s['gaps']} lost){detail}"
    )


def main(args) -> int:
    return watch("hz", args, _line)
