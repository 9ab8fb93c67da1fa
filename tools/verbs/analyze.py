"""`liquidlab analyze FILE -o DIR`: plots, 3-D renders, VTK files and a Markdown report."""

from __future__ import annotations

from pathlib import Path

from ..common import err, out, positive_int

NAME = "analyze"
HELP = "plots (volumes, levels, ledger, colour), pyvista renders, VTK files and report.md of a recording"


def add_arguments(parser):
    parser.add_argument("file", help="an MCAP recording")
    parser.add_argument("-o", "--out", type=Path, required=True, help="output directory")
    parser.add_argument("--times", type=float, nargs="+", metavar="S", help="render the scene at these times (s)")
    parser.add_argument("--renders", type=positive_int, default=3, help="renders spread over the run (default 3)")
    parser.add_argument("--vtk-frames", type=positive_int, default=20, help="liquid bodies exported for ParaView")
    parser.add_argument("--size", default="480x360", help="render size WxH")


def main(args) -> int:
    from liquidlab.nodes.recording.reader import RecordingError

    from ..analysis.report import analyze

    try:
        size = tuple(int(v) for v in args.size.lower().split("x"))
        if len(size) != 2 or min(size) < 1:
            raise ValueError
    except ValueError:
        err(f"analyze: --size {args.size!r}: expected WxH, e.g. 480x360")
        return 2
    try:
        written = analyze(Path(args.file), args.out, args.times, args.renders, args.vtk_frames, size)
    except RecordingError as exc:
        err(f"analyze: {exc}")
        return 2
    out(f"wrote {written['report']}")
    return 0
