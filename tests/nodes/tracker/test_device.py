"""The emulated firmware: command handling, defaults, reset, alignment and boresight."""

import numpy as np
import pytest

from liquidlab.nodes.tracker.device import DeviceConfig, IsotrakDevice
from liquidlab.nodes.tracker.motion import Still, Sweep
from liquidlab.nodes.tracker.records import Layout, decode_record
from liquidlab.nodes.world.rotation import euler_to_matrix


def replies(device, data, t=1.0):
    return [wire for wire, _ in device.receive(data, t)]


def test_power_up_defaults_are_the_references():
    device = IsotrakDevice(Still())
    (record,) = replies(device, b"P")
    # List 2,4,1 in inches, ASCII: (30, 0, 10) cm = (11.81, 0, 3.94) in.
    assert record == b"01*  11.81   0.00   3.94   0.00   0.00   0.00\r\n"
    assert not device.settings.continuous


def test_poll_gives_one_record_per_active_station_station_1_first():
    device = IsotrakDevice(Still(), DeviceConfig(stations=(2, 1)))
    out = replies(device, b"uP")
    assert [r[:2] for r in out] == [b"01", b"02"]
    assert out[1] == b"02   30.00  20.00  10.00   0.00   0.00   0.00\r\n"
    replies(device, b"l2,0\r")
    assert [r[:2] for r in replies(device, b"P")] == [b"01"]


def test_single_letters_act_without_a_terminator_and_parameters_wait_for_cr():
    device = IsotrakDevice(Still())
    assert replies(device, b"uO2,11") == []
    assert device.settings.items == (2, 4, 1) and not device.settings.inches
    replies(device, b",1\r\n")  # the LF after CR is tolerated
    assert device.settings.items == (2, 11, 1)
    (record,) = replies(device, b"P")
    assert record == b"01*  30.00   0.00  10.00 1.0000 0.0000 0.0000 0.0000\r\n"


@pytest.mark.parametrize("command", [b"O2,9\r", b"O2,16\r", b"Ox\r", b"Z", b"x1,2\r", b"B3\r"])
def test_bad_commands_give_an_error_record_with_error_in_columns_4_to_8(command):
    device = IsotrakDevice(Still())
    (reply,) = replies(device, command)
    assert reply[3:8] == b"ERROR" and reply.startswith(b"2") and reply.endswith(b"\r\n")
    assert device.settings.items == (2, 4, 1)


def test_status_record_is_at_least_21_bytes_and_shows_the_settings():
    device = IsotrakDevice(Still())
    (reply,) = replies(device, b"ufCS")
    assert reply.startswith(b"21S00B") and len(reply) >= 21  # binary | cm | continuous


def test_ctrl_y_is_busy_then_back_to_power_up_defaults():
    device = IsotrakDevice(Still(), DeviceConfig(reset_busy_s=2.0))
    replies(device, b"ufO2,11\rC", t=1.0)
    assert replies(device, b"\x19P", t=1.0) == []  # input after ^Y is dropped
    assert replies(device, b"P", t=2.9) == []
    (record,) = replies(device, b"P", t=3.1)
    assert record.startswith(b"01*  11.81") and not device.settings.continuous


def test_binary_position_scale_is_the_same_in_inches_and_cm():
    device = IsotrakDevice(Still())
    (inch,) = replies(device, b"fO2,4\rP")
    (cm,) = replies(device, b"uP")
    assert inch == cm


def test_alignment_and_boresight_change_what_is_reported():
    device = IsotrakDevice(Sweep())
    replies(device, b"u")
    # Alignment: origin (10, 0, 0), +X along device +Y, +Y along device -X.
    replies(device, b"A1,10,0,0,10,200,0,-190,0,0\r")
    _, truth = device.record(1, 2.0)
    position, euler, _ = Sweep().at(2.0)
    axes = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])  # columns: the new X, Y, Z
    np.testing.assert_allclose(truth.position_cm, axes.T @ (position - [10, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(euler_to_matrix(truth.euler_deg), axes.T @ euler_to_matrix(euler), atol=1e-12)
    replies(device, b"B1\r", t=2.0)
    np.testing.assert_allclose(device.truth(1, 2.0).euler_deg, 0, atol=1e-9)
    replies(device, b"b1\rR1\r")
    np.testing.assert_allclose(device.truth(1, 2.0).position_cm, position, atol=1e-12)


def test_records_decode_to_the_truth():
    device = IsotrakDevice(Sweep())
    replies(device, b"uO2,4,11,1\r")
    wire, truth = device.record(1, 3.3)
    _, _, values = decode_record(Layout((2, 4, 11, 1)), wire)
    np.testing.assert_allclose(values[2], truth.position_cm, atol=0.005)
    np.testing.assert_allclose(values[11], truth.quaternion, atol=0.00005)


def test_hemisphere_ambiguity_mirrors_positions_behind_the_hemisphere_vector():
    device = IsotrakDevice(Still(), DeviceConfig(hemisphere_flip=True))  # at (30, 0, 10) cm
    np.testing.assert_allclose(device.truth(1, 0.0).position_cm, [30, 0, 10])
    replies(device, b"H1,-1,0,0\r")  # now the -X hemisphere is the one in use
    np.testing.assert_allclose(device.truth(1, 0.0).position_cm, [-30, 0, -10])
    plain = IsotrakDevice(Still())
    replies(plain, b"H1,-1,0,0\r")
    np.testing.assert_allclose(plain.truth(1, 0.0).position_cm, [30, 0, 10])
