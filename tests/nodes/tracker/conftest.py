"""Fixtures for the tracker tests: emulators on real ptys, always stopped."""

import time

import numpy as np
import pytest

from liquidlab.nodes.tracker.device import DeviceConfig
from liquidlab.nodes.tracker.emulator import Emulator


@pytest.fixture
def make_emulator():
    """Start emulators (fast reset); each is stopped, its pty closed, after the test."""
    started = []

    def make(path="sweep", baud=115200, **config):
        config.setdefault("reset_busy_s", 0.1)
        em = Emulator(path, DeviceConfig(**config), baud=baud).start()
        started.append(em)
        return em

    yield make
    for em in started:
        em.stop(timeout=2.0)


def collect(port, seconds, until=None):
    """Poll a TrackerPort for up to ``seconds``; returns (samples, statuses seen)."""
    samples, statuses, end = [], [], time.monotonic() + seconds
    while time.monotonic() < end:
        samples += port.poll(0.02)
        statuses.append(port.status)
        if until is not None and until(samples, port):
            break
    return samples, statuses


def assert_in_order(samples, records, tol):
    """Each sample is the next record's exact pose; only records marked lost may be skipped.

    A record that a fault touched may still arrive intact (say the garbage ended in the very
    byte it displaced); then it must decode to its own pose like any other.
    """
    j = 0
    for s in samples:
        while j < len(records) and not close(s, records[j][0], tol):
            assert records[j][1], f"record {j} was not touched by a fault but is missing"
            j += 1
        assert j < len(records), f"sample {s} is no record that was sent"
        j += 1
    assert all(lost for _, lost in records[j:]), "untouched records missing at the end"


def close(sample, truth, tol):
    wrapped = (sample.euler_deg - truth.euler_deg + 180) % 360 - 180
    return (
        sample.station == truth.station
        and np.all(np.abs(sample.position_cm - truth.position_cm) <= tol["position"])
        and np.all(np.abs(wrapped) <= tol["euler"])
    )
