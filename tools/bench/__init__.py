"""Benchmark suites for `liquidlab bench`: each module has run(out_dir, quick) -> dict."""


class Pacer:
    """Sleeps until the next tick of a fixed rate, as a node's timer does between its ticks.

    A process that sleeps between ticks finds its caches and branch predictors cold when it
    wakes (on this VM a tick then costs about 1.5-2x a back-to-back one), so a tick timed
    while paced is what a running node sees, and one timed back to back is its lower bound.
    """

    def __init__(self, rate_hz: float):
        import time

        self._period, self._clock, self._sleep = 1.0 / rate_hz, time.perf_counter, time.sleep
        self._due = self._clock()

    def wait(self) -> None:
        self._due = max(self._due + self._period, self._clock())
        self._sleep(max(0.0, self._due - self._clock()))
