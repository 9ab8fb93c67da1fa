"""Commands as bytes, and the incremental parser on streams with garbage and cut records."""

import os
import random

import numpy as np
import pytest

from liquidlab.nodes.tracker import protocol
from liquidlab.nodes.tracker.device import IsotrakDevice
from liquidlab.nodes.tracker.motion import Sweep
from liquidlab.nodes.tracker.protocol import Parser, parse_status_reply
from liquidlab.nodes.tracker.records import Layout, RecordFormatError

from .conftest import assert_in_order

ASCII_TOL = {"position": 0.005 + 1e-9, "euler": 0.005 + 1e-9}
BINARY_TOL = {"position": 0.5 * 166.32 / 32768 + 1e-9, "euler": 0.5 * 180 / 32768 + 1e-9}


def test_command_bytes():
    assert protocol.output_list((2, 4, 1)) == b"O2,4,1\r"
    assert protocol.units(True) == b"u" and protocol.units(False) == b"U"
    assert protocol.data_format(True) == b"f" and protocol.data_format(False) == b"F"
    assert protocol.boresight(1) == b"B1\r" and protocol.unboresight(2) == b"b2\r"
    assert protocol.reset_alignment(1) == b"R1\r"
    assert protocol.hemisphere(1, (0, 0, 1)) == b"H1,0,0,1\r"
    assert protocol.position_filter(0.2, 0.2, 0.8, 0.8) == b"x0.2,0.2,0.8,0.8\r"
    assert protocol.attitude_filter(0.2, 0.2, 0.8, 0.8) == b"v0.2,0.2,0.8,0.8\r"
    assert protocol.alignment(1, (0, 0, 0), (200, 0, 0), (0, 200, 0)) == b"A1,0,0,0,200,0,0,0,200,0\r"
    assert (protocol.RESET, protocol.SUSPEND, protocol.RESUME) == (b"\x19", b"\x13", b"\x11")
    with pytest.raises(RecordFormatError, match="unknown item"):
        protocol.output_list((2, 8))


def test_parser_needs_position_and_orientation():
    with pytest.raises(RecordFormatError, match="needs item 2"):
        Parser(Layout((4, 1)))


def stream_of(layout, n, seed=1):
    """n records from the device model, with their truths."""
    device = IsotrakDevice(Sweep())
    device.settings.items, device.settings.binary, device.settings.inches = layout.items, layout.binary, False
    records = [device.record(1 + k % 2, 0.37 * k) for k in range(n)]
    return [w for w, _ in records], [t for _, t in records]


def assert_matches(samples, truths, tol):
    assert len(samples) == len(truths)
    for s, t in zip(samples, truths):
        assert s.station == t.station
        np.testing.assert_allclose(s.position_cm, t.position_cm, atol=tol["position"], rtol=0)
        wrapped = (s.euler_deg - t.euler_deg + 180) % 360 - 180
        np.testing.assert_allclose(wrapped, 0, atol=tol["euler"])


@pytest.mark.parametrize("binary", [False, True])
def test_byte_by_byte_feeding_decodes_every_record(binary):
    layout = Layout((2, 4, 1) if not binary else (2, 4), binary)
    wires, truths = stream_of(layout, 40)
    parser, samples = Parser(layout), []
    for i, byte in enumerate(b"".join(wires)):
        samples += parser.feed(bytes([byte]), t_ns=i)
    assert_matches(samples, truths, BINARY_TOL if binary else ASCII_TOL)
    assert parser.counters.records == 40 and parser.counters.bad_bytes == 0
    # The arrival time is that of the chunk holding the record's last byte.
    assert samples[0].t_ns == layout.wire_length - 1


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("seed", range(int(os.environ.get("TRACKER_SEEDS", 8))))
def test_garbage_and_cuts_cost_at_most_the_records_they_touch(binary, seed):
    # Binary records have no checksum: the driver's binary list (2, 4, 11) cross-checks the
    # Euler angles against the quaternion, which is what keeps cut records out.
    rng = random.Random(seed)
    layout = Layout((2, 4, 1) if not binary else (2, 4, 11), binary)
    wires, truths = stream_of(layout, 300, seed)
    stream, records, faults = bytearray(), [], 0
    for wire, truth in zip(wires, truths):
        fault = rng.random()
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60)))
        if fault < 0.1:  # garbage between records: the record must survive
            stream += junk + wire
        elif fault < 0.2:  # garbage inside the record: that record may be lost
            k = rng.randrange(1, len(wire))
            stream += wire[:k] + junk + wire[k:]
        elif fault < 0.3:  # a partial record
            stream += wire[: rng.randrange(1, len(wire))]
        else:
            stream += wire
        records.append((truth, 0.1 <= fault < 0.3))
        faults += fault < 0.3
    parser, samples, pos = Parser(layout), [], 0
    while pos < len(stream):  # feed in random chunks, as reads from a port come
        n = rng.randrange(1, 200)
        samples += parser.feed(bytes(stream[pos : pos + n]))
        pos += n
    assert_in_order(samples, records, BINARY_TOL if binary else ASCII_TOL)
    c = parser.counters
    assert c.records == len(samples) >= sum(not lost for _, lost in records)
    replies = sum(map(len, parser.replies))  # noise can look like a text reply; harmless
    assert c.bad_bytes + parser.pending + replies == len(stream) - c.records * layout.wire_length
    assert 0 < c.resyncs <= faults


def test_replies_mixed_with_records_are_kept_apart():
    layout = Layout((2, 4, 1))
    wires, truths = stream_of(layout, 3)
    reply = b"21S00A    2.00    ISOTRAK II emulator\r\n"
    parser = Parser(layout)
    samples = parser.feed(wires[0] + reply + wires[1] + b"2 EERROR b'Z' -99\r\n" + wires[2])
    assert_matches(samples, truths, ASCII_TOL)
    assert list(parser.replies) == [reply, b"2 EERROR b'Z' -99\r\n"]
    assert parser.counters.bad_bytes == 0 and parser.counters.resyncs == 0


def test_garbage_that_looks_like_a_reply_does_not_eat_a_record():
    layout = Layout((2, 4, 1))
    wires, truths = stream_of(layout, 2)
    parser = Parser(layout)
    samples = parser.feed(wires[0] + b"21Sjunk" + wires[1])
    assert_matches(samples, truths, ASCII_TOL)
    assert parser.counters.bad_bytes == 7 and not parser.replies


def test_status_reply():
    info = parse_status_reply(b"21S00A    2.00    ISOTRAK II emulator\r\n")
    assert info["binary"] is False and info["centimetres"] is True and info["continuous"] is True
    assert parse_status_reply(b"2 some other status layout  \r\n")["flags"] is None
    for bad in (b"21S002\r\n", b"01   12.34  -5.67   8.90  45.00 -10.50 179.99\r\n"):
        with pytest.raises(ValueError, match="not a status record"):
            parse_status_reply(bad)
