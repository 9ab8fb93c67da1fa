"""Record layouts and encodings against the reference's worked examples, byte for byte."""

import numpy as np
import pytest

from liquidlab.nodes.tracker.records import Layout, RecordFormatError, decode_record, encode_record, pack7, unpack7

# isotrak2-protocol.md 3.4 (b): default list 2,4,1 in cm.
DEFAULT_RECORD = b"01   12.34  -5.67   8.90  45.00 -10.50 179.99\r\n"
# 3.4 (a): the manual's example, list 2,11,0 (note the run-together negative fields).
MANUAL_RECORD = b"01   28.57 -10.28  13.95-0.9713-0.0093 0.1473 0.1855 "
# 4.5: list 2,11 binary, position (10, -20, 5) cm, azimuth 90 deg.
BINARY_RECORD = bytes.fromhex("B0 31 20 32 07 1C 70 68 59 03 02 5A 00 00 00 05 00 02 5A 02")


def test_layout_lengths_match_the_reference():
    assert Layout((2, 4, 1)).wire_length == 47
    assert Layout((2, 11, 1)).wire_length == 54
    assert Layout((2, 11, 0)).wire_length == 53
    assert Layout((2, 11), binary=True).raw_length == 17
    assert Layout((2, 11), binary=True).wire_length == 20


def test_unknown_items_are_rejected_with_the_list():
    with pytest.raises(RecordFormatError, match=r"unknown item\(s\) \[9\]"):
        Layout((2, 9))


def test_ascii_default_record_is_byte_exact():
    values = {2: [12.34, -5.67, 8.90], 4: [45.0, -10.5, 179.99]}
    assert encode_record(Layout((2, 4, 1)), 1, b" ", values) == DEFAULT_RECORD
    station, status, decoded = decode_record(Layout((2, 4, 1)), DEFAULT_RECORD)
    assert (station, status) == (1, ord(" "))
    np.testing.assert_array_equal(decoded[2], [12.34, -5.67, 8.90])
    np.testing.assert_array_equal(decoded[4], [45.0, -10.5, 179.99])


def test_manual_example_with_fields_running_together():
    station, _, decoded = decode_record(Layout((2, 11, 0)), MANUAL_RECORD)
    assert station == 1
    np.testing.assert_array_equal(decoded[2], [28.57, -10.28, 13.95])
    np.testing.assert_array_equal(decoded[11], [-0.9713, -0.0093, 0.1473, 0.1855])
    values = {2: decoded[2], 11: decoded[11]}
    assert encode_record(Layout((2, 11, 0)), 1, b" ", values) == MANUAL_RECORD


def test_binary_worked_example_is_byte_exact():
    layout = Layout((2, 11), binary=True)
    wire = encode_record(layout, 1, b" ", {2: [10.0, -20.0, 5.0], 11: [0.70711, 0, 0, 0.70711]})
    assert wire == BINARY_RECORD
    _, _, decoded = decode_record(layout, BINARY_RECORD)
    np.testing.assert_allclose(decoded[2], np.array([1970, -3940, 985]) * 166.32 / 32768)
    np.testing.assert_allclose(decoded[11], np.array([23170, 0, 0, 23170]) / 32767)


def test_non_finite_values_print_in_ascii_and_are_refused_in_binary():
    values = {2: [np.nan, 0, 0], 4: [0, 0, 0]}
    assert b"    nan" in encode_record(Layout((2, 4, 1)), 1, b" ", values)
    with pytest.raises(RecordFormatError, match="item 2: binary counts cannot carry"):
        encode_record(Layout((2, 4), binary=True), 1, b" ", values)


def test_inches_are_converted_to_cm():
    layout = Layout((2, 4, 1))
    wire = encode_record(layout, 2, b"@", {2: [2.54, -25.4, 0.0], 4: [0, 0, 0]}, inches=True)
    assert wire.startswith(b"02@   1.00 -10.00   0.00")
    station, status, decoded = decode_record(layout, wire, inches=True)
    assert (station, status) == (2, ord("@"))
    np.testing.assert_allclose(decoded[2], [2.54, -25.4, 0.0])


def test_binary_angles_wrap_and_positions_saturate():
    layout = Layout((2, 4), binary=True)
    wire = encode_record(layout, 1, b" ", {2: [500.0, -500.0, 0.0], 4: [180.0, -90.0, 179.9]})
    _, _, decoded = decode_record(layout, wire)
    np.testing.assert_allclose(decoded[2], [32767 * 166.32 / 32768, -166.32, 0.0])
    np.testing.assert_allclose(decoded[4], [-180.0, -90.0, 179.9], atol=180 / 32768)


@pytest.mark.parametrize("raw", [b"0", b"01 abcdefg", bytes(range(128, 145)), bytes(range(17))])
def test_pack7_round_trip_and_only_the_first_byte_has_bit_7(raw):
    raw = b"0" + raw[1:] if raw[:1] != b"0" else raw
    wire = pack7(raw)
    assert wire[0] & 0x80 and not any(b & 0x80 for b in wire[1:])
    assert unpack7(wire) == raw


def test_unpack7_rejects_broken_packing():
    assert unpack7(BINARY_RECORD[1:]) is None  # no start marker
    assert unpack7(BINARY_RECORD[:5] + b"\x85" + BINARY_RECORD[6:]) is None  # stray high bit
    assert unpack7(BINARY_RECORD[:-1] + b"\x0a") is None  # high bit for a missing 4th byte


@pytest.mark.parametrize(
    "bad",
    [
        b"11   12.34  -5.67   8.90  45.00 -10.50 179.99\r\n",  # record type
        b"03   12.34  -5.67   8.90  45.00 -10.50 179.99\r\n",  # station
        b"01X  12.34  -5.67   8.90  45.00 -10.50 179.99\r\n",  # status byte
        b"01   12.3x  -5.67   8.90  45.00 -10.50 179.99\r\n",  # digit
        b"01   12.34  -5.67   8.90  45.00 -10.50 179.99\n\r",  # terminator
        b"01   12.34  -5.67   8.90    nan -10.50 179.99\r\n",  # not a number
        b"01   12.34  -5.67   8.90  45.00 -10.50 179.9\r\n",  # short
    ],
)
def test_invalid_ascii_records_are_refused(bad):
    assert decode_record(Layout((2, 4, 1)), bad) is None


def test_unconfirmed_details_are_parameters():
    letter = b"01B  12.34  -5.67   8.90  45.00 -10.50 179.99\r\n"
    assert decode_record(Layout((2, 4, 1)), letter) is None
    assert decode_record(Layout((2, 4, 1), status_letters=True), letter)[1] == ord("B")
    # Binary Euler scale: 90 deg is 16384 counts at the default 180 deg full scale, 8192 at 360.
    for full_scale, counts in ((180.0, 16384), (360.0, 8192)):
        layout = Layout((2, 4), binary=True, euler_full_scale_deg=full_scale)
        raw = unpack7(encode_record(layout, 1, b" ", {2: [0, 0, 0], 4: [90.0, 0, 0]}))
        assert int.from_bytes(raw[9:11], "little", signed=True) == counts
    with pytest.raises(RecordFormatError, match="euler_full_scale_deg"):
        Layout((2, 4), binary=True, euler_full_scale_deg=0)
