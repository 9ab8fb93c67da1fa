"""The player's read-ahead: every message once, in order, within its bounds; and a dense stream
(no gap long enough to serve the node between sends) still obeys `/play/control`."""

from __future__ import annotations

import time

import numpy as np
import pytest

from liquidlab.messages import SurfaceColour, codec
from liquidlab.nodes.runtime import graph as g
from liquidlab.tools.recording import Recording, RecordingWriter, player

pytestmark = pytest.mark.timeout(60)
FAR = float("inf")


def _frames(rec: Recording) -> list[list[bytes]]:
    return [m.frames for m in rec.messages()]


def test_read_ahead_gives_every_message_once_in_order(tmp_path, synthetic):
    synthetic(tmp_path / "s.mcap", n=300, period_s=0.001, particles_every=7)
    with Recording(tmp_path / "s.mcap") as rec:
        ahead = player._Ahead(rec.messages(), lambda m: m.frames)
        assert ahead.read(FAR)  # the whole (small) file at once
        assert not ahead.read(FAR)  # nothing left to read
        got = []
        while (item := ahead.pop()) is not None:
            got.append(item[1])
        assert got == _frames(rec)


def test_read_ahead_reads_nothing_when_a_send_is_near(tmp_path, synthetic):
    synthetic(tmp_path / "s.mcap", n=10)
    with Recording(tmp_path / "s.mcap") as rec:
        ahead = player._Ahead(rec.messages(), lambda m: m.frames)
        assert not ahead.read(time.perf_counter())
        assert ahead.pop()[0].log_time == rec.start_ns  # still read on demand


def test_read_ahead_holds_at_most_its_byte_bound(tmp_path):
    grid = SurfaceColour(
        origin=np.zeros(3),
        spacing=0.003,
        rgba=np.zeros((256, 256, 4), np.float32),
        mask=np.ones((256, 256), dtype=bool),
    )  # 1 MiB of colour, 64 KiB of mask
    w = RecordingWriter(tmp_path / "big.mcap")
    for i in range(40):
        w.add(codec.encode("/colour/surface/tank", grid, "c:1:a", i + 1, i * 1000), i * 1000)
    w.close()
    with Recording(tmp_path / "big.mcap") as rec:
        ahead = player._Ahead(rec.messages(), lambda m: m.frames)
        ahead.read(FAR)
        held = len(ahead._queue)
        assert 1 <= held < 40 and ahead._bytes < player.AHEAD_BYTES + (2 << 20)
        n = 0
        while ahead.pop() is not None:
            n += 1
        assert n == 40  # the rest is read as it is needed


def test_a_dense_stream_still_pauses_and_stops_on_command(lab, procs, listen, tmp_path, synthetic, receive, wait):
    procs.start("run", "hub")
    wait(lambda: g.hub_running(procs.graph))
    synthetic(tmp_path / "s.mcap", n=20000, period_s=0.001, particles_every=100000)  # 20 s, a send every 1 ms
    sock = listen(b"/input/pose")
    time.sleep(0.3)
    play = lab.verb("play", str(tmp_path / "s.mcap"))
    assert receive(sock, lambda got: len(got) >= 100, timeout=10)
    command = '{"command": "%s", "args": {}}'
    assert procs.cli("topic", "pub", "/play/control", "Command", command % "pause", "--once").returncode == 0
    time.sleep(0.5)  # what was in flight when the pause arrived
    end = time.monotonic() + 3.0  # is read until 0.1 s pass without a message (or 3 s, if it never pauses)
    while receive(sock, lambda got: len(got) >= 100, timeout=0.1) and time.monotonic() < end:
        pass
    assert receive(sock, lambda got: False, timeout=1.0) == []
    assert procs.cli("topic", "pub", "/play/control", "Command", command % "stop", "--once").returncode == 0
    assert play.wait(10) == 0
