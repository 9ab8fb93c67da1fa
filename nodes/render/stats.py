"""Frame statistics over a sliding window: fps and frame-time percentiles (pure)."""

from __future__ import annotations

from collections import deque

import numpy as np


class FrameStats:
    """Frame rate and frame time over the last `window` frames.

    Parameters
    ----------
    window : int
        How many frames the statistics cover.

    Notes
    -----
    `add(start_s, end_s)` records one frame: the time spent drawing it (end - start) and when
    it ended. fps counts frames per second of elapsed time between frame ends, so it includes
    any time spent waiting between frames; the percentiles are of the drawing time alone.
    """

    def __init__(self, window: int = 120) -> None:
        if window < 2:
            raise ValueError(f"stats window: need at least 2 frames, got {window}")
        self._ends: deque[float] = deque(maxlen=window)
        self._ms: deque[float] = deque(maxlen=window)

    def add(self, start_s: float, end_s: float) -> None:
        """Record a frame drawn from `start_s` to `end_s` (seconds on one monotonic clock)."""
        if not end_s >= start_s:
            raise ValueError(f"stats frame: end {end_s} is before start {start_s}")
        self._ends.append(end_s)
        self._ms.append((end_s - start_s) * 1e3)

    def __len__(self) -> int:
        return len(self._ms)

    @property
    def fps(self) -> float:
        """Frames per second over the window (0 until two frames have ended)."""
        if len(self._ends) < 2 or self._ends[-1] <= self._ends[0]:
            return 0.0
        return (len(self._ends) - 1) / (self._ends[-1] - self._ends[0])

    def percentile(self, q: float) -> float:
        """The `q`-th percentile of the frame time in milliseconds (0 when empty)."""
        return float(np.percentile(self._ms, q)) if self._ms else 0.0

    def summary(self) -> dict[str, float]:
        """The fields of a RenderStats message: `fps`, `frame_ms_p50`, `frame_ms_p99`."""
        return {"fps": self.fps, "frame_ms_p50": self.percentile(50), "frame_ms_p99": self.percentile(99)}
