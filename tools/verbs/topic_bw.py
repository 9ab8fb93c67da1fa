"""`liquidlab topic bw TOPIC`: bytes per second on a topic, from frame sizes and publish times."""

from ._watch import add_watch_arguments, watch

NAME = "topic bw"
HELP = "bandwidth of a topic (frame sizes over the publisher's time; payloads are not decoded)"


add_arguments = add_watch_arguments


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
