"""The `tracker` node: ISOTRAK II samples (port.py) to `/tracker/samples` and, calibrated, `/input/pose`."""

from __future__ import annotations

import time

import numpy as np

from liquidlab.messages import Pose, TrackerSample, topics
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.world.checks import comma_vector

from .calibration import Calibration
from .port import PortConfig, TrackerPort

FLOW = ("none", "rtscts", "dsrdtr", "xonxoff")
READ_S = 0.02  # each timer tick waits up to this long on the serial port, returning as records come
STATUS_EVERY_S = 0.5  # with no records, the link's status is still published this often


class TrackerNode(Node):
    """Reads the tracker on `port`; station `station` moves `target`, or with `stations` each
    listed station its own target (two hands: `stations=1:cup,2:tube`). `/tracker/zero`
    ("zero") makes the first station's current pose map to `offset`, upright; the others keep
    where they are from it."""

    kind = "tracker"
    parameters = (
        Param("port", str, "", "serial device path of the tracker (or of its emulator)"),
        Param("baud", int, 115200, "line rate (8N1)", minimum=1),
        Param("format", str, "ascii", "record format", choices=("ascii", "binary")),
        Param("flow", str, "none", "host flow control", choices=FLOW),
        Param("station", int, 1, "the receiver that moves the target", choices=(1, 2)),
        Param("target", str, "cup", "container the pose is for"),
        Param("stations", str, "", "station:target pairs, e.g. 1:cup,2:tube (empty: station moves target)"),
        Param("scale", float, 1.0, "world metres per metre of tracker motion", minimum=1e-6),
        Param("offset", str, "0,0.3,0", "x,y,z: world position (m) of the zero point"),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        p = self.params
        if not p.port:
            raise ValueError("tracker: parameter 'port': give the serial device (port=/dev/ttyUSB0)")
        flow = {name: p.flow == name for name in FLOW[1:]}
        self.port = TrackerPort(PortConfig.from_params(p.port, p.baud, p.format, **flow))
        self.calibration = Calibration(
            scale=p.scale, offset=comma_vector(p.offset, "x,y,z", "tracker: parameter 'offset'")
        )
        self.targets = station_targets(p.stations) if p.stations else {p.station: p.target}
        self.primary = next(iter(self.targets))  # the station zeroing and quiet status go by
        self.samples = self.publisher(topics.TRACKER_SAMPLES)
        self.pose = self.publisher(topics.POSE)
        self.subscribe(topics.TRACKER_ZERO, self.on_zero)
        self.last: dict[int, TrackerSample] = {}
        self.status, self._status_sent = "", 0.0
        self.timer(1e-3, self.read)

    def read(self) -> None:
        for s in self.port.poll(READ_S):
            sample = TrackerSample(
                station=s.station,
                position_cm=s.position_cm,
                euler_deg=s.euler_deg,
                button=s.button,
                status=self.port.status,
            )
            if s.station in self.targets:
                self.send_pose(sample, self.targets[s.station])  # first: the first send after a quiet spell costs most
            self.samples.publish(sample)
            self.last[s.station] = sample
            self._status_sent = time.monotonic()
        self.watch_status()

    def send_pose(self, sample: TrackerSample, target: str) -> None:
        pose = self.calibration.pose(sample.position_cm, sample.euler_deg)
        if pose is None:  # not finite: never becomes a pose
            self.count(
                "rejected_samples",
                f"station {sample.station}: sample {sample.position_cm} cm, {sample.euler_deg} deg is not finite",
            )
            return
        self.pose.publish(Pose(target=target, position=pose[0], orientation=pose[1]))

    def watch_status(self) -> None:
        """Log status changes; while no records come, publish the status with the last sample."""
        status = self.port.status
        if status != self.status:
            self.log.info("%s: %s%s", self.params.port, status, f" ({self.port.error})" if self.port.error else "")
            self.status = status
        self.counters.update(self.port.counters)
        if time.monotonic() - self._status_sent >= STATUS_EVERY_S:
            self._status_sent = time.monotonic()
            last = self.last.get(self.primary)
            self.samples.publish(
                TrackerSample(
                    station=self.primary,
                    status=status,
                    position_cm=last.position_cm if last else np.zeros(3),
                    euler_deg=last.euler_deg if last else np.zeros(3),
                )
            )

    def on_zero(self, msg) -> None:
        last = self.last.get(self.primary)
        if msg.command != "zero" or last is None:
            reason = "is not 'zero'" if msg.command != "zero" else "before any sample"
            self.count("rejected_commands", f"{topics.TRACKER_ZERO.name}: {msg.command!r} {reason}")
            return
        self.calibration.zero_here(last.position_cm, last.euler_deg)
        self.log.info("zeroed at %s cm, %s deg", last.position_cm, last.euler_deg)

    def on_shutdown(self) -> None:
        self.port.close()


def station_targets(text: str) -> dict[int, str]:
    """``stations`` ("1:cup,2:tube") as {station: target}, or ValueError naming the pair and the
    form it should have: stations 1 or 2 (the ISOTRAK II's receiver ports), each once."""
    out: dict[int, str] = {}
    for pair in text.split(","):
        station, _, target = pair.strip().partition(":")
        if station.strip() not in ("1", "2") or not target.strip():
            raise ValueError(f"tracker: parameter 'stations': {pair!r} is not station:target with station 1 or 2")
        if int(station) in out:
            raise ValueError(f"tracker: parameter 'stations': station {station.strip()} is given twice")
        out[int(station)] = target.strip()
    return out
