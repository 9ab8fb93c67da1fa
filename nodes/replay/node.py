"""The `replay` node: re-publishes a recording's `/input/pose` with its original timing."""

from __future__ import annotations

import time

from liquidlab.messages import Pose, topics
from liquidlab.messages.fields import DecodeError
from liquidlab.nodes.recording.reader import Recording, RecordingError
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param


class ReplayNode(Node):
    """Plays the poses of the recording `file` at `rate` times their recorded pace.

    Playback starts once something subscribes to `/input/pose` (unless `wait` is false). Each
    pose is checked as a subscriber would check it (a NaN or a non-unit quaternion is
    counted under `rejected_poses` and skipped) and published afresh: new stamp, our sequence.
    """

    kind = "replay"
    parameters = (
        Param("file", str, "", "recording (MCAP) to take the poses from"),
        Param("rate", float, 1.0, "playback speed (2: twice as fast)", minimum=1e-3),
        Param("loop", bool, False, "start again after the last pose (else stop publishing)"),
        Param("wait", bool, True, "start when something subscribes to /input/pose (else at once)"),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        if not self.params.file:
            raise ValueError("replay: parameter 'file': give the recording to play (file=PATH.mcap)")
        try:
            with Recording(self.params.file) as rec:
                self.recorded = sorted(rec.messages([topics.POSE.name]), key=lambda m: m.log_time)
                found = ", ".join(sorted(rec.topics)) or "none"
        except RecordingError as exc:
            raise ValueError(f"replay: parameter 'file': {exc}") from None
        if not self.recorded:
            raise ValueError(f"replay: {self.params.file}: no {topics.POSE.name} messages (topics: {found})")
        self.pose = self.publisher(topics.POSE)
        self.times_s = [(m.log_time - self.recorded[0].log_time) * 1e-9 for m in self.recorded]
        # A loop's period: the recording plus one mean gap, so its last and first poses do not
        # coincide (and a one-pose recording repeats once a second).
        n, duration = len(self.times_s), self.times_s[-1]
        self.period_s = duration + (duration / (n - 1) if n > 1 and duration > 0 else 1.0)
        self.next = 0
        self.start: float | None = None
        self._timer = self.timer(0.02, self.play)

    def play(self) -> None:
        """Publish every pose that is due, then sleep until the next one."""
        if self.start is None:
            # A message published before the hub has passed on the subscriptions is lost (the
            # slow joiner): wait until the registry shows a subscriber, polling every 20 ms.
            if self.params.wait and not self.pose.has_subscribers():
                return
            self.start = time.monotonic()
        self._timer.cancel()
        elapsed_s = (time.monotonic() - self.start) * self.params.rate
        while self.next < len(self.recorded) and self.times_s[self.next] <= elapsed_s:
            self.send(self.recorded[self.next])
            self.next += 1
        if self.next == len(self.recorded):
            if not self.params.loop:
                self.log.info("played %d poses from %s", self.next, self.params.file)
                return
            self.next, self.start = 0, self.start + self.period_s / self.params.rate
            elapsed_s -= self.period_s
        wait_s = (self.times_s[self.next] - elapsed_s) / self.params.rate
        self._timer = self.timer(max(wait_s, 1e-4), self.play)

    def send(self, recorded) -> None:
        try:
            msg = recorded.decode()
        except DecodeError as exc:
            at = (recorded.log_time - self.recorded[0].log_time) * 1e-9
            self.count("rejected_poses", f"{self.params.file}: pose at {at:.3f} s: {exc}")
            return
        if not isinstance(msg, Pose):
            self.count("rejected_poses", f"{self.params.file}: a {type(msg).__name__} on {topics.POSE.name}")
            return
        self.pose.publish(Pose(target=msg.target, position=msg.position, orientation=msg.orientation))
