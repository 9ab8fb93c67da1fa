"""The graph clock: wall time when live, the newest `/clock` stamp when following a recording."""

from __future__ import annotations

import time


class GraphClock:
    """Nanosecond time for message stamps. With ``sim=True`` it reads 0 until the first /clock."""

    def __init__(self, sim: bool = False):
        self.sim = sim
        self._sim_now = 0

    def now(self) -> int:
        return self._sim_now if self.sim else time.time_ns()

    def set(self, stamp_ns: int) -> None:
        """Follow a /clock message (time never runs backwards except on an explicit restart: 0)."""
        if stamp_ns >= self._sim_now or stamp_ns == 0:
            self._sim_now = stamp_ns
