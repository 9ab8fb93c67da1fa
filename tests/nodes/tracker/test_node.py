"""The tracker node as a process, end to end against the emulator on a real pty."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from liquidlab.messages import Command, topics
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(60)

POSITION_CM = np.array([30.0, 5.0, 10.0])
EULER_DEG = np.array([90.0, 0.0, 0.0])  # azimuth: a turn about device +Z (down)


class Held:
    """A motion path: the receiver held still at a known pose."""

    def at(self, t):
        return POSITION_CM.copy(), EULER_DEG.copy(), 0


def start_tracker(procs, **params):
    """The node in its own process: `liquidlab run tracker --param ...`."""
    return procs.node("tracker", **params)


class Probe(Node):
    kind = "probe"

    def __init__(self, **kw):
        super().__init__(**kw)
        self.poses, self.samples = [], []
        self.subscribe(topics.POSE, self.poses.append, policy="all")
        self.subscribe(topics.TRACKER_SAMPLES, self.samples.append, policy="all")
        self.zero = self.publisher(topics.TRACKER_ZERO)

    def spin_until(self, predicate, timeout=15.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.spin_once(0.02)
            if predicate():
                return
        pytest.fail(
            f"not within {timeout} s: {len(self.poses)} poses, statuses {sorted({s.status for s in self.samples})}"
        )


@pytest.fixture
def probe(procs):
    procs.start("run", "hub")
    p = Probe()
    yield p
    p.close()


@pytest.mark.parametrize("fmt", ["ascii", "binary"])
def test_samples_and_calibrated_poses_zero_here_and_scale(make_emulator, procs, probe, fmt):
    em = make_emulator(Held())
    start_tracker(procs, port=em.device_path, format=fmt, offset="0.1,0.3,0", target="beaker")
    probe.spin_until(lambda: len(probe.poses) >= 10)
    sample = probe.samples[-1]
    tol = 0.006 if fmt == "ascii" else 0.01
    assert sample.station == 1 and sample.status == "ok"
    np.testing.assert_allclose(sample.position_cm, POSITION_CM, atol=tol)
    np.testing.assert_allclose(sample.euler_deg, EULER_DEG, atol=tol)
    # Device X forward -> world -z, Y right -> +x, Z down -> -y: (30, 5, 10) cm -> (0.05, -0.1, -0.3) m.
    pose = probe.poses[-1]
    assert pose.target == "beaker"
    np.testing.assert_allclose(pose.position, [0.1 + 0.05, 0.3 - 0.1, -0.3], atol=tol / 100)
    # A turn by +90 deg about device +Z is a turn by -90 deg about world +y.
    h = math.radians(-90) / 2
    np.testing.assert_allclose(pose.orientation, [math.cos(h), 0, math.sin(h), 0], atol=1e-3)
    probe.zero.publish(Command(command="zero"))
    probe.spin_until(lambda: np.allclose(probe.poses[-1].position, [0.1, 0.3, 0.0], atol=1e-3))
    np.testing.assert_allclose(probe.poses[-1].orientation, [1, 0, 0, 0], atol=1e-3)


def test_stations_move_their_own_targets_and_zero_keeps_them_apart(make_emulator, procs, probe):
    """Two receivers, station 2 held 20 cm to device +Y (world +x) of station 1."""
    em = make_emulator(Held(), stations=(1, 2))
    start_tracker(procs, port=em.device_path, stations="1:cup, 2:tube", offset="0,0.3,0")
    probe.spin_until(lambda: {"cup", "tube"} <= {p.target for p in probe.poses[-10:]})
    last = {p.target: p for p in probe.poses}
    np.testing.assert_allclose(last["cup"].position, [0.05, 0.2, -0.3], atol=1e-4)
    np.testing.assert_allclose(last["tube"].position, [0.25, 0.2, -0.3], atol=1e-4)
    probe.zero.publish(Command(command="zero"))
    zeroed = {"cup": [0.0, 0.3, 0.0], "tube": [0.2, 0.3, 0.0]}  # station 1 at the offset, 2 still 20 cm off

    def both_zeroed() -> bool:  # each target's newest pose (the other's may still be from before the zero)
        newest = {p.target: p.position for p in probe.poses}
        return all(np.allclose(newest.get(t, np.full(3, np.nan)), at, atol=1e-3) for t, at in zeroed.items())

    probe.spin_until(both_zeroed)


def test_a_nan_pose_never_reaches_input_pose(make_emulator, procs, probe):
    em = make_emulator(Held())
    start_tracker(procs, port=em.device_path)
    probe.spin_until(lambda: len(probe.poses) >= 5)
    sent_before = len(em.sent)
    em.nan_next(20)
    em.inject_garbage(40, inside=True)
    probe.spin_until(lambda: len(em.sent) > sent_before + 40 and len(probe.poses) >= 30)
    nan_sent = sum(bool(np.isnan(r.truth.position_cm).any()) for r in em.sent)
    assert nan_sent == 20  # the device did send them
    assert all(np.all(np.isfinite(p.position)) and np.all(np.isfinite(p.orientation)) for p in probe.poses)
    assert all(np.all(np.isfinite(s.position_cm)) for s in probe.samples)
    np.testing.assert_allclose(probe.poses[-1].position, [0.05, 0.2, -0.3], atol=1e-4)  # still going


def test_no_device_is_a_status_not_a_crash(procs, probe, tmp_path):
    proc = start_tracker(procs, port=str(tmp_path / "ttyNONE"))
    probe.spin_until(lambda: any(s.status == "disconnected" for s in probe.samples))
    probe.zero.publish(Command(command="zero"))  # nothing to zero at: counted, not fatal
    probe.spin_until(lambda: len([s for s in probe.samples if s.status == "disconnected"]) >= 3)
    assert proc.poll() is None and not probe.poses


@pytest.mark.parametrize(
    "params, reason",
    [
        ({}, "parameter 'port': give the serial device"),
        ({"port": "x", "offset": "0,1"}, "parameter 'offset': '0,1' is not three numbers"),
        ({"port": "x", "format": "binary", "flow": "xonxoff"}, "xonxoff with binary output"),
        ({"port": "x", "format": "hex"}, "'hex' is not one of ascii, binary"),
        ({"port": "x", "stations": "1:cup,3:tube"}, "parameter 'stations': '3:tube' is not station:target"),
        ({"port": "x", "stations": "1:cup,1:tube"}, "parameter 'stations': station 1 is given twice"),
    ],
)
def test_bad_parameters_stop_the_node_with_the_reason(procs, params, reason):
    proc = start_tracker(procs, **params)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2 and reason in out
