"""`liquidlab tracker emulate`: an emulated ISOTRAK II on a pseudo-terminal, for demos and tests.

It prints the device path (a stable symlink to the pty) on the first line of stdout, then runs
until Ctrl-C, SIGTERM or ``--duration``. Point the tracker node's ``port`` parameter at it.
"""

from __future__ import annotations

import argparse
import signal
import threading
from pathlib import Path

from ..common import err, positive_float

NAME = "tracker emulate"
HELP = "run an emulated Polhemus ISOTRAK II on a pseudo-terminal and print its device path"


def _stations(text: str) -> tuple[int, ...]:
    try:
        stations = tuple(sorted({int(s) for s in text.split(",")}))
    except ValueError:
        stations = ()
    if not stations or not set(stations) <= {1, 2}:
        raise argparse.ArgumentTypeError(f"--stations {text!r}: give 1, 2 or 1,2")
    return stations


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--path", default="demo", help="motion: a built-in path (demo, sweep, still) or a .toml/.csv keyframe file")
    add(
        "--baud",
        type=int,
        default=115200,
        help="the device's baud switch; a host at another rate gets garbage (115200)",
    )
    add("--link", type=Path, help="where to create the device path (default: a temporary one)")
    add("--stations", type=_stations, default=(1,), help="receivers plugged in: 1, 2 or 1,2")
    add("--rate", type=positive_float, default=60.0, help="records per second, all stations (60)")
    add("--reset-busy", type=float, default=3.0, help="seconds a Ctrl-Y reset takes (3)")
    add("--streaming", action="store_true", help="continuous output already on at power-up")
    add("--garbage-every", type=positive_float, help="inject a garbage burst every this many seconds")
    add("--garbage-bytes", type=int, default=16, help="bytes per garbage burst (16)")
    add("--duration", type=positive_float, help="stop after this many seconds (default: until stopped)")


def main(args: argparse.Namespace) -> int:
    from liquidlab.nodes.tracker.device import DeviceConfig
    from liquidlab.nodes.tracker.emulator import Emulator
    from liquidlab.nodes.tracker.motion import MotionPathError, load_path

    try:
        path = load_path(args.path)
    except MotionPathError as e:
        err(f"liquidlab tracker emulate: --path: {e}")
        return 2
    if args.link is not None and not args.link.parent.is_dir():
        err(f"liquidlab tracker emulate: --link {args.link}: no such directory")
        return 2
    config = DeviceConfig(
        stations=args.stations, update_hz=args.rate, reset_busy_s=args.reset_busy, streaming_at_powerup=args.streaming
    )
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    em = Emulator(path, config, baud=args.baud, link=args.link).start()
    try:
        print(em.device_path, flush=True)
        deadline = float("inf") if args.duration is None else em.now() + args.duration
        every = args.garbage_every or float("inf")
        next_garbage = em.now() + every
        while not stop.wait(0.05) and em.now() < deadline:
            if em.now() >= next_garbage:
                em.inject_garbage(args.garbage_bytes)
                next_garbage += every
    except KeyboardInterrupt:
        pass
    finally:
        em.stop()
    return 0
