"""Fixtures for recording tests: verb processes (before the verbs are in the CLI table), recordings."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

# Runs one verb module as `liquidlab VERB` would: its own parser, its main, its exit status.
SHIM = (
    "import argparse, importlib, sys; m = importlib.import_module('liquidlab.tools.verbs.' + sys.argv[1]); "
    "p = argparse.ArgumentParser(prog='liquidlab ' + m.NAME); m.add_arguments(p); "
    "sys.exit(m.main(p.parse_args(sys.argv[2:])))"
)
HUB_RECORDING = (
    "import sys; from liquidlab.nodes.runtime.run import setup_logging; setup_logging(); "
    "from liquidlab.tools.recording.inhub import main; sys.exit(main(sys.argv[1], *sys.argv[2:]))"
)


class Lab:
    """Starts verb modules and in-hub recorders as real processes in the test's graph; kills them at teardown."""

    def __init__(self, procs):
        self.procs = procs
        self.env = {**os.environ, "LIQUIDLAB_GRAPH": procs.graph, "PYTHONUNBUFFERED": "1"}

    def _popen(self, argv: list[str], **kw) -> subprocess.Popen:
        return self.procs.popen(argv, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)

    def verb(self, module: str, *args: str, **kw) -> subprocess.Popen:
        return self._popen([sys.executable, "-c", SHIM, module, *args], **kw)

    def run_verb(self, module: str, *args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
        proc = self.verb(module, *args)
        out, _ = proc.communicate(timeout=timeout)
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, "")

    def node(self, target: str, *params: str) -> subprocess.Popen:
        """Run a Node class ("module:Class") as `liquidlab run` would, with KEY=VALUE params."""
        module, _, cls = target.partition(":")
        code = (
            f"import sys; from liquidlab.nodes.runtime.run import run_node; from {module} import {cls}; "
            f"sys.exit(run_node({cls}, None, dict(a.split('=', 1) for a in sys.argv[1:])))"
        )
        return self._popen([sys.executable, "-c", code, *params])

    def recording_hub(self, out, topics: str = "") -> subprocess.Popen:
        return self._popen([sys.executable, "-c", HUB_RECORDING, str(out), topics])

    @staticmethod
    def stop(proc: subprocess.Popen, timeout: float = 10.0) -> str:
        """SIGINT, then wait for a clean exit; returns its output (fails the test on a hang)."""
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=timeout)
        return out


@pytest.fixture
def lab(procs):
    return Lab(procs)


T0 = 1_700_000_000_000_000_000  # the synthetic recordings' start (ns)


def synthetic(path, n: int = 100, period_s: float = 0.01, particles_every: int = 10):
    """A recording written directly: a latched View at T0, poses every period, particles now and then.

    Returns the frames of every message in log-time order, as recorded.
    """
    import numpy as np

    from liquidlab.messages import Particles, Pose, View, codec
    from liquidlab.tools.recording import RecordingWriter

    w = RecordingWriter(path)
    view = View(
        eye=np.array([0.0, 0.5, 1.0]),
        target=np.zeros(3),
        up=np.array([0.0, 1.0, 0.0]),
        fov_deg=45.0,
        width=64,
        height=48,
    )
    written = [codec.encode("/render/view", view, "render:1:a", 1, T0, codec.FLAG_LATCHED)]
    w.add(written[0], T0)
    rng = np.random.default_rng(0)
    for i in range(1, n + 1):
        t = T0 + int(i * period_s * 1e9)
        pose = Pose(target="cup", position=np.array([0.01 * i, 0.3, 0.0]), orientation=np.array([1.0, 0, 0, 0]))
        written.append(codec.encode("/input/pose", pose, "talker:2:b", i, t))
        w.add(written[-1], t)
        if i % particles_every == 0:
            p = Particles(
                positions=rng.random((50, 3), dtype=np.float32), colours=rng.random((50, 4), dtype=np.float32)
            )
            written.append(codec.encode("/liquid/particles", p, "liquid:3:c", i // particles_every, t + 1000))
            w.add(written[-1], t + 1000)
    w.close()
    return [[bytes(f) for f in frames] for frames in written]


@pytest.fixture
def listen(graph):
    """`listen(prefix=b"")`: a SUB socket on the hub's XPUB (connect before traffic; closed at teardown)."""
    import zmq

    from liquidlab.nodes.runtime import graph as g

    sockets = []

    def make(prefix: bytes = b""):
        sock = zmq.Context.instance().socket(zmq.SUB)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.SUBSCRIBE, prefix)
        sock.connect(g.endpoints(graph).subscribe)
        sockets.append(sock)
        return sock

    yield make
    for sock in sockets:
        sock.close(linger=0)


def receive(sock, until, timeout: float = 10.0, topics=("/render/view", "/input/pose", "/liquid/particles")):
    """Frames (as bytes) of messages on `topics` with their receive times, until `until(list)` or timeout."""
    import time

    got: list[tuple[float, list[bytes]]] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end and not until(got):
        if sock.poll(50):
            frames = sock.recv_multipart()
            if frames[0][:-1].decode() in topics:
                got.append((time.perf_counter(), frames))
    return got


@pytest.fixture(name="synthetic")
def synthetic_fixture():
    """The `synthetic(path, ...)` recording maker."""
    return synthetic


@pytest.fixture(name="receive")
def receive_fixture():
    """The `receive(sock, until, ...)` helper."""
    return receive
