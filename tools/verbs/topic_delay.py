"""`liquidlab topic delay TOPIC`: how old a topic's messages are when they get here."""

from ._watch import add_watch_arguments, watch

NAME = "topic delay"
HELP = "age of a topic's messages on arrival (their publish time to this tool; payloads are not decoded)"


add_arguments = add_watch_arguments


def _line(s: dict) -> str:
    d = s["delay_ms"]
    if d["mean"] is None:
        return f"no timed message ({s['received']} received, {s['gaps']} lost)"
    return (
        f"average delay: {d['mean']:.3f} ms (p50 {d['p50']:.3f} p99 {d['p99']:.3f} min {d['min']:.3f} "
        f"max {d['max']:.3f} std {d['std']:.3f} ms; {s['received']} received, {s['gaps']} lost)"
    )


def main(args) -> int:
    return watch("delay", args, _line)
