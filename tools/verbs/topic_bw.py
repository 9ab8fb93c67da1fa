"""`liquidlab topic bw TOPIC`: bytes per second on a topic, from frame sizes and publish times."""

from ._watch import watch

NAME = "topic bw"
HELP = "bandwidth of a topic (frame sizes over the publisher's time; payloads are not decoded)"


def add_arguments(parser):
    parser.add_argument("topic", help="topic name (a trailing '*' matches a prefix)")
    parser.add_argument("--window", type=float, default=10.0, help="window in seconds of publisher time")
    parser.add_argument("--duration", type=float, help="stop after this many seconds (default: Ctrl-C)")
    parser.add_argument("--json", action="store_true", help="print one JSON summary per report")


def _human(bps: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if bps < 1000 or unit == "GB":
            return f"{bps:.2f} {unit}/s"
        bps /= 1000
    return ""


def _line(s: dict) -> str:
    size = s["size_B"]
    detail = f" mean {size['mean']:.0f} B min {size['min']:.0f} B max {size['max']:.0f} B" if size["mean"] else ""
    return f"{_human(s['bandwidth_Bps'])} ({s['received']} messages, {s['gaps']} lost){detail}"


def main(args) -> int:
    return watch("bw", args, _line)
