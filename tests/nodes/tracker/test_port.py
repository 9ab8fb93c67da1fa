"""The real driver (TrackerPort, pyserial) against the emulator over a real pty."""

import select
import time

import numpy as np
import pytest

from liquidlab.nodes.tracker.calibration import Calibration
from liquidlab.nodes.tracker.port import DeviceError, PortConfig, TrackerError, TrackerPort

from .conftest import assert_in_order, collect

# Quantisation (half a step) of each format, plus float rounding.
TOL = {"ascii": (0.005, 0.005), "inches": (0.005 * 2.54, 0.005), "binary": (0.5 * 166.32 / 32768, 0.5 * 180 / 32768)}
IN_ORDER_TOL = {k: {"position": p + 1e-9, "euler": e + 1e-9} for k, (p, e) in TOL.items()}


@pytest.fixture
def make_port():
    ports = []

    def make(path, **kw):
        port = TrackerPort(PortConfig(path, **kw))
        ports.append(port)
        return port

    yield make
    for port in ports:
        port.close()


def assert_samples_are_the_truth(samples, sent, tol):
    """Every intact record sent arrives, in order, as its exact pose within quantisation."""
    intact = [r.truth for r in sent if r.intact]
    assert len(samples) == len(intact) > 0
    pos_tol, deg_tol = tol
    for s, t in zip(samples, intact):
        assert s.station == t.station and s.button == t.button
        np.testing.assert_allclose(s.position_cm, t.position_cm, atol=pos_tol + 1e-9, rtol=0)
        wrapped = (s.euler_deg - t.euler_deg + 180) % 360 - 180
        np.testing.assert_allclose(wrapped, 0, atol=deg_tol + 1e-9)


def drain(port, em, seconds=0.6):
    """Stream for a while, then stop the device and read what is still in flight."""
    samples, statuses = collect(port, seconds)
    em.device.settings.continuous = False
    samples += collect(port, 0.3)[0]
    return samples, statuses


@pytest.mark.parametrize("fmt, kw", [("ascii", {}), ("inches", {"centimetres": False}), ("binary", {"binary": True})])
def test_records_decode_to_the_emulators_truth(make_emulator, make_port, fmt, kw):
    em = make_emulator(stations=(1, 2))
    port = make_port(em.device_path, **kw)
    samples, statuses = drain(port, em)
    assert_samples_are_the_truth(samples, list(em.sent), TOL[fmt])
    assert {s.station for s in samples} == {1, 2}
    assert statuses[-1] == "ok" and port.error is None
    assert port.counters["bad_bytes"] == 0 and port.counters["resyncs"] == 0


def test_binary_quaternion_list_matches_the_rotation(make_emulator, make_port):
    em = make_emulator()
    port = make_port(em.device_path, binary=True, items=(2, 11))
    samples, _ = drain(port, em, 0.3)
    intact = [r.truth for r in em.sent if r.intact]
    for s, t in zip(samples, intact):
        np.testing.assert_allclose(s.quaternion, t.quaternion, atol=0.5 / 32767 + 1e-9)
    assert_samples_are_the_truth(samples, list(em.sent), (TOL["binary"][0], 0.01))


@pytest.mark.parametrize("binary", [False, True])
def test_garbage_and_partial_records_cost_only_the_records_they_touch(make_emulator, make_port, binary):
    em = make_emulator()
    port = make_port(em.device_path, binary=binary)
    samples, statuses = collect(port, 0.2)
    for k in range(12):
        em.inject_garbage(5 + 7 * k, inside=k % 3 == 1)
        if k % 3 == 2:
            em.cut_next(1 + 3 * k % 19)
        if k % 4 == 0:
            em.drop_bytes_next(1 + k)
        if binary and k % 4 == 1:
            em.stray_high_bit_next()
        more, seen = collect(port, 0.05)
        samples, statuses = samples + more, statuses + seen
    more, seen = drain(port, em, 0.2)
    # A touched record may be lost, or (when a fault happens to leave it whole) arrive exact.
    records = [(r.truth, not r.intact) for r in em.sent]
    # the faults did cost records (at least half of the 12 rounds; a fault that lands between
    # records can leave them all whole, more often when the machine is busy)
    assert sum(lost for _, lost in records) >= 6
    assert_in_order(samples + more, records, IN_ORDER_TOL["binary" if binary else "ascii"])
    assert "resyncing" in statuses + seen and port.counters["resyncs"] >= 1


def test_nan_records_never_become_samples_or_poses(make_emulator, make_port):
    em = make_emulator()
    port = make_port(em.device_path)
    cal = Calibration()
    samples, _ = collect(port, 0.1)
    em.nan_next(5)
    # the next five records (83 ms at 60 Hz), polled to a deadline for this VM's stalls (~100 ms)
    more, _ = collect(port, 5.0, until=lambda s, p: sum(np.isnan(r.truth.position_cm).any() for r in em.sent) >= 5)
    more += drain(port, em, 0.1)[0]
    poses = [cal.pose(s.position_cm, s.euler_deg) for s in samples + more]
    assert all(p is not None and np.all(np.isfinite(p[0])) for p in poses)
    assert sum(np.isnan(r.truth.position_cm).any() for r in em.sent) == 5
    assert b"nan" in b"".join(r.wire for r in em.sent)
    assert_samples_are_the_truth(samples + more, list(em.sent), TOL["ascii"])


def test_unplug_is_reported_and_replug_is_followed_within_2_s(make_emulator, make_port):
    em = make_emulator()
    port = make_port(em.device_path, backoff_s=(0.05, 1.0))
    assert collect(port, 1.0, until=lambda s, p: len(s) > 3)[0]
    em.unplug()
    _, statuses = collect(port, 0.8)
    assert statuses[-1] == "disconnected" and "No such file" in port.error
    em.replug()
    t0 = time.monotonic()
    samples, _ = collect(port, 3.0, until=lambda s, p: len(s) > 0)
    assert samples and time.monotonic() - t0 < 2.0
    assert port.status == "ok" and port.counters["reconnects"] == 1


def test_baud_mismatch_is_a_clear_error_not_wrong_poses(make_emulator, make_port):
    em = make_emulator(baud=9600, streaming_at_powerup=True)
    port = make_port(em.device_path, baud=115200, backoff_s=(0.05, 0.2))
    samples, statuses = collect(port, 1.0)
    assert samples == [] and statuses[-1] == "baud-mismatch"
    assert "115200 baud" in port.error and "another baud rate" in port.error
    em.replug(baud=115200)  # the switches set right: it recovers by itself
    samples, _ = collect(port, 2.0, until=lambda s, p: len(s) > 0)
    assert samples and port.status == "ok"


def test_a_silent_device_goes_stale_then_ok_and_a_long_silence_reconnects(make_emulator, make_port):
    em = make_emulator()
    port = make_port(em.device_path, stale_after_s=0.2, reconnect_after_s=0.8)
    collect(port, 0.2)
    em.stall(0.5)
    _, statuses = collect(port, 0.8)
    assert "stale" in statuses and statuses[-1] == "ok" and port.counters["reconnects"] == 0
    em.stall(1.2)
    samples, statuses = collect(port, 2.0, until=lambda s, p: p.counters["reconnects"] and s)
    assert port.counters["reconnects"] == 1 and samples


def test_connects_to_a_device_that_streams_and_after_a_reset(make_emulator, make_port):
    em = make_emulator(streaming_at_powerup=True, reset_busy_s=0.2)
    port = make_port(em.device_path, reset=True, reset_wait_s=0.6)  # 0.4 s of margin for this VM's stalls
    samples, _ = drain(port, em, 0.3)
    # What was streamed before the driver's own "C" is flushed; everything after it arrives
    # (a reset restores inches; the driver then set cm).
    t_start = max(t for t, data in em.received if data.endswith(b"C"))
    assert samples and port.counters["bad_bytes"] == 0
    assert_samples_are_the_truth(samples, [r for r in em.sent if r.t_ns > t_start], TOL["ascii"])
    host = b"".join(data for _, data in em.received)
    assert host == b"c\x19Fu" + b"O2,4,1\r" + b"SC"  # stop, reset, configure, check, stream


def test_a_node_can_wait_on_the_file_descriptor_and_poll_without_blocking(make_emulator, make_port):
    em = make_emulator()
    port = make_port(em.device_path)
    assert port.fileno() is None
    collect(port, 1.0, until=lambda s, p: p.fileno() is not None)
    samples = []
    t0 = time.monotonic()
    while len(samples) < 10 and time.monotonic() - t0 < 2.0:
        if select.select([port.fileno()], [], [], 0.1)[0]:
            t = time.monotonic()
            samples += port.poll(0)
            # not blocking: a (re)connect would take the 0.5 s reply timeout; 0.2 s leaves room
            # for one of this VM's stalls (up to ~80 ms seen)
            assert time.monotonic() - t < 0.2
    assert len(samples) >= 10 and port.status == "ok"


def test_a_configuration_the_device_refuses_is_a_clear_error(make_emulator, make_port):
    em = make_emulator(items=(0, 1, 2, 3, 4))  # firmware without the quaternion item
    port = make_port(em.device_path, binary=True)  # asks for 2,4,11
    samples, statuses = collect(port, 0.3)
    assert samples == [] and statuses[-1] == "disconnected"
    assert "rejected the configuration" in port.error and "ERROR" in port.error
    with pytest.raises(DeviceError, match="O2,4,11"):
        port.connect()


def test_no_device_and_bad_configurations_are_named(tmp_path, make_port):
    port = make_port(str(tmp_path / "ttyNONE"))
    assert port.poll(0.05) == [] and port.status == "disconnected"
    assert "ttyNONE" in port.error
    with pytest.raises(TrackerError, match="xonxoff with binary"):
        TrackerPort(PortConfig("x", binary=True, xonxoff=True))
    with pytest.raises(TrackerError, match="items 0 and 1"):
        TrackerPort(PortConfig("x", binary=True, items=(2, 4, 1)))
    with pytest.raises(TrackerError, match="parameter format: 'hex'"):
        PortConfig.from_params("x", 115200, "hex")
    with pytest.raises(TrackerError, match="parameter baud"):
        PortConfig.from_params("x", -1)
    assert PortConfig.from_params("x", 9600, "binary") == PortConfig("x", 9600, binary=True)
