"""The emulator as a host sees it: pyserial on the real pty, raw bytes, line settings."""

import os
import time

import pytest
import serial

from liquidlab.nodes.tracker.emulator import Emulator


def read_for(port, seconds, until=lambda got: False):
    """What the port gives in ``seconds``, or until ``until(got)`` (a reply awaited: polled to a
    deadline far past its due time, for this VM's stalls of ~100 ms)."""
    got, end = bytearray(), time.monotonic() + seconds
    while time.monotonic() < end and not until(got):
        got += port.read(max(1, port.in_waiting))
    return bytes(got)


@pytest.fixture
def host():
    opened = []

    def open_(path, baud=115200, **kw):
        port = serial.Serial(path, baud, timeout=0.02, **kw)
        opened.append(port)
        return port

    yield open_
    for port in opened:
        port.close()


def test_answers_without_echo_and_what_it_sends_is_its_record(make_emulator, host):
    em = make_emulator()
    port = host(em.device_path)
    port.write(b"uP")
    reply = read_for(port, 5.0, until=lambda got: len(got) >= 47)
    assert reply == em.sent[-1].wire and len(reply) == 47  # no echo of "uP" (it would come first)
    assert em.sent[-1].intact


def test_reads_the_host_line_settings(make_emulator, host):
    em = make_emulator()
    host(em.device_path, 57600, rtscts=True)
    line = em.host_line()
    assert line["baud"] == 57600 and line["bits"] == 8 and line["rtscts"] and not line["parity"]
    assert not em.line_matches()


@pytest.mark.parametrize("baud, low, high", [(115200, 40, 70), (9600, 12, 21)])
def test_streams_at_the_device_rate_but_never_faster_than_the_line(make_emulator, host, baud, low, high):
    em = make_emulator(baud=baud)
    port = host(em.device_path, baud)
    port.write(b"uC")
    data = read_for(port, 1.0)
    # 60 Hz, or 9600 baud / 10 bits / 47 bytes = 20.4 records per second.
    assert low <= data.count(b"\r\n") <= high


def test_ctrl_s_and_ctrl_q_suspend_and_resume(make_emulator, host):
    em = make_emulator()
    port = host(em.device_path)
    port.write(b"C\x13")
    read_for(port, 0.1)
    assert len(read_for(port, 0.3)) < 47  # at most the rest of a record read in two parts
    port.write(b"\x11")
    assert len(read_for(port, 5.0, until=lambda got: got)) > 0


def test_baud_mismatch_garbles_output_and_ignores_commands(make_emulator, host):
    em = make_emulator(baud=115200)
    port = host(em.device_path, 9600)
    port.write(b"uO2,11\rP")
    data = read_for(port, 0.3)
    assert data and b"01" not in data and em.garbled_bytes > 0
    assert em.device.settings.items == (2, 4, 1) and em.device.settings.inches


def test_unplug_removes_the_path_and_replug_brings_a_new_pty(make_emulator, host):
    em = make_emulator()
    port = host(em.device_path)
    old = os.path.realpath(em.device_path)
    em.unplug()
    assert not os.path.lexists(em.device_path)
    with pytest.raises(serial.SerialException):
        port.read(10)
    em.replug()
    assert os.path.realpath(em.device_path) != old
    port2 = host(em.device_path)
    port2.write(b"P")
    assert read_for(port2, 5.0, until=lambda got: len(got) >= 2).startswith(b"01")


def test_stop_leaves_nothing_behind():
    em = Emulator("still").start()
    path = em.device_path
    em.stop()
    assert not os.path.lexists(path) and not os.path.exists(os.path.dirname(path))


def test_a_stalled_device_sends_nothing_then_resumes(make_emulator, host):
    em = make_emulator()
    port = host(em.device_path)
    port.write(b"C")
    read_for(port, 0.1)
    em.stall(0.5)
    read_for(port, 0.05)  # what it wrote before the stall (more than a record if this VM stalled us)
    assert read_for(port, 0.25) == b""  # 0.2 s of the stall left for this VM's own stalls
    assert read_for(port, 0.6).count(b"\r\n") >= 3
    em.stop()
    em.stop()  # stopping twice is harmless
