"""Headless frame sinks: an MP4 through imageio's ffmpeg, or a numbered PNG sequence."""

from __future__ import annotations

import pathlib
import time

import numpy as np

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi")


class FrameLimit:
    """Stop after `frames` frames or `seconds` of wall time, whichever comes first.

    Parameters
    ----------
    frames : int or None
        The most frames to accept; None for no limit.
    seconds : float or None
        The most wall-clock seconds since the first frame; None for no limit.
    """

    def __init__(self, frames: int | None = None, seconds: float | None = None) -> None:
        if frames is not None and frames < 0:
            raise ValueError(f"frames: must be >= 0, got {frames}")
        if seconds is not None and not seconds >= 0:
            raise ValueError(f"seconds: must be >= 0, got {seconds}")
        self.frames, self.seconds = frames, seconds
        self.count = 0
        self._start: float | None = None

    def take(self) -> bool:
        """Count one frame; False once the limit is reached (that frame is not to be written)."""
        now = time.monotonic()
        if self._start is None:
            self._start = now
        if self.done(now):
            return False
        self.count += 1
        return True

    def done(self, now: float | None = None) -> bool:
        """Whether no more frames are wanted."""
        if self.frames is not None and self.count >= self.frames:
            return True
        if self.seconds is not None and self._start is not None:
            return (time.monotonic() if now is None else now) - self._start >= self.seconds
        return False


class PngSequence:
    """Writes frames to files named by a printf pattern such as ``out/frame_%04d.png``."""

    def __init__(self, pattern: str, start: int = 0) -> None:
        try:
            pattern % 0
        except (TypeError, ValueError):
            msg = f"out: a PNG pattern needs one integer field like %04d, got {pattern!r}"
            raise ValueError(msg) from None
        self.pattern, self.index = pattern, start
        pathlib.Path(pattern % 0).parent.mkdir(parents=True, exist_ok=True)

    def write(self, frame: np.ndarray) -> pathlib.Path:
        """Write one (h, w, 3|4) uint8 frame; returns its path."""
        from PIL import Image

        path = pathlib.Path(self.pattern % self.index)
        # Level 1 is several times faster than the default and barely larger for renders.
        Image.fromarray(_checked(frame)).save(path, compress_level=1)
        self.index += 1
        return path

    def close(self) -> None:
        """Nothing to flush: every frame is already a closed file."""


class Video:
    """Writes frames to a video file through imageio's bundled ffmpeg (H.264 for .mp4)."""

    def __init__(self, path: str, fps: float = 60.0) -> None:
        import imageio.v2 as imageio

        pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
        # macro_block_size=2: yuv420p needs even sizes; the default 16 would rescale frames.
        self._writer = imageio.get_writer(path, fps=fps, macro_block_size=2, quality=7)
        self.path = path

    def write(self, frame: np.ndarray) -> None:
        """Append one (h, w, 3|4) uint8 frame."""
        self._writer.append_data(_checked(frame)[..., :3])

    def close(self) -> None:
        """Finish the file (writes the index; a video not closed may be unreadable)."""
        self._writer.close()


def open_sink(out: str, fps: float = 60.0) -> PngSequence | Video:
    """A sink for `out`: a video for a video suffix, a PNG sequence for a %d pattern."""
    if pathlib.Path(out).suffix.lower() in VIDEO_SUFFIXES:
        return Video(out, fps)
    if pathlib.Path(out).suffix.lower() == ".png":
        return PngSequence(out)
    raise ValueError(f"out: expected a video ({', '.join(VIDEO_SUFFIXES)}) or a PNG pattern, got {out!r}")


def _checked(frame: np.ndarray) -> np.ndarray:
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] not in (3, 4):
        raise ValueError(f"frame: expected (h, w, 3|4) uint8, got {frame.shape} {frame.dtype}")
    return frame
