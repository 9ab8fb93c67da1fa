"""A graph on tcp ($LIQUIDLAB_HUB): loopback by default, beyond it only with CURVE keys.

Real processes, real tcp sockets and real CurveZMQ handshakes (the hub's ZAP handler decides).
"""

from __future__ import annotations

import json
import signal
import socket
import sys
import time

import pytest
import zmq

from liquidlab.messages import codec, topics
from liquidlab.nodes.runtime import graph as g
from liquidlab.nodes.runtime import keys
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(60)


class Probe(Node):
    kind = "probe"

    def __init__(self, **kw):
        super().__init__(auto_hub=False, **kw)
        self.got = []
        self.subscribe(topics.POSE, self.got.append, policy="all")


@pytest.fixture
def hub_at(monkeypatch):
    """`hub_at(host)`: set $LIQUIDLAB_HUB to `host` on free ports; returns the first port."""

    def set_hub(host: str) -> int:
        port = g.free_tcp_port("::" if host.startswith("[") else "0.0.0.0")
        monkeypatch.setenv(g.HUB_ENV, f"tcp://{host}:{port}")
        return port

    return set_hub


@pytest.fixture
def key_folder(tmp_path, monkeypatch):
    """A key folder made by keys.create, named by $LIQUIDLAB_KEYS for the test and its children."""
    folder = tmp_path / "keys"
    keys.create(folder)
    monkeypatch.setenv(keys.KEYS_ENV, str(folder))
    return folder


def _receives(probe: Probe, count: int = 5) -> bool:
    return probe.spin_until(lambda: len(probe.got) >= count, timeout_s=20)


@pytest.mark.parametrize("host", ["127.0.0.1", "::1"])
def test_a_loopback_tcp_graph_carries_messages_and_listens_on_loopback_only(
    procs, graph, wait, listening, hub_at, host
):
    port = hub_at(f"[{host}]" if ":" in host else host)
    procs.start("run", "talker", "--param", "rate=50")  # starts the hub too
    assert wait(lambda: g.hub_pid(graph), timeout=30)  # a loaded machine takes seconds to start two processes
    probe = Probe()
    try:
        assert _receives(probe)
        listed = procs.cli("node", "list", "--json")
        assert listed.returncode == 0, listed.stderr
        assert "talker" in [n["name"] for n in json.loads(listed.stdout)]
        pids = [p.pid for p in procs.procs] + [g.hub_pid(graph)]
        assert listening(pids) == {(host, port + i) for i in range(4)}
        assert not [f for f in g.endpoints().socket_files() if f.exists()]
        assert not any((g.endpoints().directory / name).exists() for name in g.SOCKETS)  # no ipc files
    finally:
        probe.close()


@pytest.mark.parametrize("host", ["0.0.0.0", "192.0.2.1", "lab-pc.example"])
def test_beyond_loopback_without_keys_nothing_starts(procs, hub_at, host, monkeypatch):
    monkeypatch.delenv(keys.KEYS_ENV, raising=False)
    port = hub_at(host)
    hub = procs.start("run", "hub")
    out, _ = hub.communicate(timeout=20)
    assert hub.returncode == 2
    assert "LIQUIDLAB_HUB" in out and "LIQUIDLAB_KEYS" in out and "liquidlab keys" in out
    for args in (("run", "talker"), ("node", "list"), ("launch", "demo")):
        done = procs.cli(*args)
        assert done.returncode == 2 and "beyond loopback" in done.stderr, (args, done.stderr)
    for offset in range(4):
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", port + offset)) != 0  # nobody listens there


def test_with_keys_the_hub_listens_where_asked_and_lets_in_only_its_keys(
    procs, graph, listening, hub_at, key_folder, tmp_path
):
    port = hub_at("0.0.0.0")
    procs.start("run", "talker", "--param", "rate=50")
    probe = Probe()
    try:
        assert _receives(probe)
        pids = [p.pid for p in procs.procs] + [g.hub_pid(graph)]
        assert listening(pids) == {("0.0.0.0", port + i) for i in range(4)}
        subscribe = g.endpoints().subscribe
        stranger = tmp_path / "stranger"
        keys.create(stranger)
        (stranger / "hub.key").write_bytes((key_folder / "hub.key").read_bytes())  # knows the hub, not let in
        assert _raw_subscriber_gets(subscribe, keys.Keys(key_folder))  # the check below can fail
        assert not _raw_subscriber_gets(subscribe, keys.Keys(stranger))
        assert not _raw_subscriber_gets(subscribe, None)  # no CURVE at all
        assert not _raw_subscriber_gets(g.endpoints().capture, keys.Keys(stranger), topic=b"")
        assert not _control_answers(keys.Keys(stranger)) and _control_answers(keys.Keys(key_folder))
        hub = procs.cli("node", "info", "hub", "--json")
        assert hub.returncode == 0, hub.stderr
        assert json.loads(hub.stdout)["refused_clients"] >= 1  # the stranger, counted (and logged)
        assert f"tcp://0.0.0.0:{port}" in json.loads(hub.stdout)["endpoints"]
        assert _receives(probe, len(probe.got) + 5)  # the graph went on
    finally:
        probe.close()


def _raw_subscriber_gets(
    endpoint: str,
    client_keys: keys.Keys | None,
    seconds: float = 1.5,
    topic: bytes = codec.topic_frame(topics.POSE.name),
) -> bool:
    """Whether a plain pyzmq SUB with these client keys (or none) receives a pose in `seconds`."""
    sock = zmq.Context.instance().socket(zmq.SUB)
    sock.linger = 0
    try:
        if client_keys:
            client_keys.client(sock)
        sock.setsockopt(zmq.SUBSCRIBE, topic)
        sock.connect(endpoint)
        return bool(sock.poll(int(seconds * 1000)))
    finally:
        sock.close()


def _control_answers(client_keys: keys.Keys, seconds: float = 1.5) -> bool:
    """Whether the hub's control socket answers a query from a DEALER with these keys."""
    sock = zmq.Context.instance().socket(zmq.DEALER)
    sock.linger = 0
    try:
        client_keys.client(sock)
        sock.connect(g.endpoints().control)
        try:  # a refused handshake can drop the DEALER's pipe, and a send then blocks for ever
            sock.send_multipart([b"query", codec.pack({"what": "hub"})], zmq.NOBLOCK)
        except zmq.Again:
            return False
        return bool(sock.poll(int(seconds * 1000)))
    finally:
        sock.close()


def test_a_machine_with_keys_of_its_own_can_be_revoked_alone(procs, graph, wait, hub_at, key_folder):
    hub_at("0.0.0.0")
    made = procs.cli("keys", str(key_folder), "--client", "tracker-pc")
    assert made.returncode == 0, made.stderr
    machine = keys.Keys(key_folder / "clients" / "tracker-pc")
    hub = procs.start("run", "hub")
    wait(lambda: g.hub_pid(graph) == hub.pid)  # the hub killed below is the one serving
    procs.start("run", "talker", "--param", "rate=50")
    subscribe = g.endpoints().subscribe
    assert wait(lambda: _raw_subscriber_gets(subscribe, machine), timeout=20)  # let in with its own pair
    (key_folder / "authorized" / "tracker-pc.key").unlink()
    hub.kill()
    hub.wait(10)
    procs.start("run", "hub")  # authorized/ is read when the hub starts
    assert wait(lambda: _raw_subscriber_gets(subscribe, keys.Keys(key_folder)), timeout=20)  # the graph goes on
    assert not _raw_subscriber_gets(subscribe, machine)


def test_a_node_whose_key_the_hub_refuses_says_so_and_stops_on_sigterm(
    procs, graph, wait, hub_at, key_folder, tmp_path
):
    hub_at("127.0.0.1")
    hub = procs.start("run", "hub")
    wait(lambda: g.hub_pid(graph) == hub.pid)
    stranger = tmp_path / "stranger"
    keys.create(stranger)
    (stranger / "hub.key").write_bytes((key_folder / "hub.key").read_bytes())
    talker = procs.start("run", "talker", "--param", "rate=50", env={keys.KEYS_ENV: str(stranger)})
    time.sleep(3.5)  # past HUB_TIMEOUT_S: its warning is due
    talker.send_signal(signal.SIGTERM)
    out, _ = talker.communicate(timeout=15)  # it used to block for ever in a heartbeat's send
    assert talker.returncode == 0
    assert "no answer from the hub at tcp://127.0.0.1:" in out


def test_the_recorder_records_a_tcp_graph_with_keys(procs, graph, wait, hub_at, key_folder, tmp_path):
    hub_at("0.0.0.0")
    procs.start("run", "talker", "--param", "rate=50")
    wait(lambda: g.hub_pid(graph) and "talker" in procs.cli("node", "list").stdout, timeout=30)
    out = tmp_path / "tcp.mcap"
    done = procs.cli("record", "-a", "-o", str(out), "--duration", "3")
    assert done.returncode == 0, done.stderr
    info = procs.cli("info", str(out), "--json")
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["topics"][topics.POSE.name]["count"] > 20


def test_a_secret_key_readable_by_others_is_refused_with_its_path(procs, hub_at, key_folder):
    hub_at("127.0.0.1")
    (key_folder / "node.key_secret").chmod(0o644)
    done = procs.cli("node", "list")
    assert done.returncode == 2
    assert str(key_folder / "node.key_secret") in done.stderr and "owner only" in done.stderr


def test_a_hub_whose_control_port_is_taken_exits_2_naming_it(procs, hub_at):
    port = hub_at("127.0.0.1")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port + 2))
        taken.listen()
        hub = procs.start("run", "hub")
        out, _ = hub.communicate(timeout=20)  # the control socket's failed bind used to hang the hub
    assert hub.returncode == 2 and f"tcp://127.0.0.1:{port + 2}" in out


def test_a_second_hub_on_ports_in_use_exits_2_naming_them(procs, graph, wait, hub_at, monkeypatch):
    port = hub_at("127.0.0.1")
    procs.start("run", "hub")
    wait(lambda: g.hub_pid(graph))
    second = procs.start("run", "hub", env={"LIQUIDLAB_GRAPH": f"{graph}-2"})
    procs.extra_graphs.append(f"{graph}-2")
    out, _ = second.communicate(timeout=20)  # it used to print why, then hang on its open sockets
    assert second.returncode == 2
    assert f"tcp://127.0.0.1:{port}" in out and "in use" in out


def test_a_hub_secret_key_readable_by_others_is_refused_with_its_path(procs, hub_at, key_folder):
    hub_at("127.0.0.1")
    (key_folder / "hub.key_secret").chmod(0o644)
    hub = procs.start("run", "hub")
    out, _ = hub.communicate(timeout=20)
    assert hub.returncode == 2 and str(key_folder / "hub.key_secret") in out and "owner only" in out


@pytest.mark.parametrize("where", [".", "authorized"])
def test_a_key_folder_others_may_write_is_refused(procs, hub_at, key_folder, where):
    hub_at("127.0.0.1")
    (key_folder / where).chmod(0o777)
    done = procs.start("run", "hub")
    out, _ = done.communicate(timeout=20)
    assert (
        done.returncode == 2
        and "writable by you only" in out
        and str((key_folder / where).resolve()).rstrip("/.") in out
    )


@pytest.mark.parametrize(
    "value",
    ["tcp://127.0.0.1", "tcp://127.0.0.1:70000", "tcp://127.0.0.1:65534", "udp://127.0.0.1:7400", "tcp://*:7400"],
)
def test_a_bad_hub_address_is_refused_naming_the_variable(procs, monkeypatch, value):
    monkeypatch.setenv(g.HUB_ENV, value)
    done = procs.cli("node", "list")
    assert done.returncode == 2
    assert "LIQUIDLAB_HUB" in done.stderr and repr(value) in done.stderr


def test_a_hub_on_another_machine_is_not_started_here(procs, hub_at, key_folder):
    port = hub_at("192.0.2.1")  # TEST-NET-1: no machine's own address
    assert not g.endpoints().local and g.hub_running()
    start = time.monotonic()
    talker = procs.start("run", "talker", "--duration", "3.5")
    out, _ = talker.communicate(timeout=30)
    assert talker.returncode == 0 and time.monotonic() - start < 25
    assert f"no answer from the hub at tcp://192.0.2.1:{port + 2}" in out  # not silence
    assert not (g.endpoints().directory / "hub.log").exists()  # spawn_hub would have written it
    done = procs.cli("node", "list")
    assert done.returncode == 1 and f"tcp://192.0.2.1:{port + 2}" in done.stderr


def test_keys_makes_a_complete_folder_and_keeps_what_is_there(procs, tmp_path):
    folder = tmp_path / "k"
    first = procs.cli("keys", str(folder), "--json")
    assert first.returncode == 0, first.stderr
    written = json.loads(first.stdout)["written"]
    assert sorted(p.rsplit("/", 2)[-1] if "authorized" not in p else "authorized/node.key" for p in written) == [
        "authorized/node.key",
        "hub.key",
        "hub.key_secret",
        "node.key",
        "node.key_secret",
    ]
    assert oct(folder.stat().st_mode & 0o777) == "0o700"
    assert all(oct((folder / f).stat().st_mode & 0o777) == "0o600" for f in ("hub.key_secret", "node.key_secret"))
    before = (folder / "hub.key_secret").read_bytes()
    again = procs.cli("keys", str(folder), "--json")
    assert json.loads(again.stdout)["written"] == [] and (folder / "hub.key_secret").read_bytes() == before
    (tmp_path / "file").write_text("")
    for bad in (tmp_path / "file", tmp_path):  # not a folder; a folder others may write
        tmp_path.chmod(0o777 if bad == tmp_path else 0o700)
        refused = procs.cli("keys", str(bad))
        assert refused.returncode == 2 and str(bad) in refused.stderr, refused.stderr
    tmp_path.chmod(0o700)
    (folder / "node.key_secret").unlink()  # a new node pair: the hub must let in the new key, not the old
    procs.cli("keys", str(folder))
    assert (folder / "authorized" / "node.key").read_bytes() == (folder / "node.key").read_bytes()
    assert (folder / "hub.key_secret").read_bytes() == before


def test_endpoints_on_tcp_are_four_consecutive_ports(monkeypatch):
    monkeypatch.setenv(g.HUB_ENV, "tcp://localhost:7400")
    ep = g.endpoints()
    assert [ep.publish, ep.subscribe, ep.control, ep.capture] == [f"tcp://localhost:{p}" for p in range(7400, 7404)]
    assert ep.local and ep.socket_files() == []
    monkeypatch.setenv(g.HUB_ENV, "tcp://[::1]:7400")
    assert g.endpoints().control == "tcp://[::1]:7402"
    monkeypatch.delenv(g.HUB_ENV)
    assert g.endpoints().publish.startswith("ipc://")


BURST = """
import numpy as np
from liquidlab.messages import SurfaceColour
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.run import close_process_node
node = Node(name="burst", auto_hub=False)
pub = node.publisher("/test/burst", SurfaceColour)
node.spin(1.0)
rgba, mask = np.zeros((160, 160, 4), np.float32), np.ones((160, 160), bool)
for _ in range({count}):
    pub.publish(SurfaceColour(origin=np.zeros(3), spacing=0.003, rgba=rgba, mask=mask))
close_process_node(node)  # at once: what is still queued must leave before the process ends
"""


def test_a_node_process_that_exits_after_a_burst_delivers_all_of_it(procs, hub_at, key_folder):
    """Over CURVE a 400 KB array takes ~1.5 ms to encrypt, so a burst is still queued when the
    publisher closes; exiting with the context open dropped the tail (80-170 of 500 in `bench graph`)."""
    hub_at("127.0.0.1")
    procs.start("run", "hub")
    count = 150
    receiver = Node(name="burst_rx", auto_hub=False)
    seqs = []
    receiver.subscribe("/test/burst", lambda m: seqs.append(m.header.seq), policy="all")
    try:
        assert receiver.spin_until(lambda: receiver.hub_connected, timeout_s=10)
        burst = procs.popen([sys.executable, "-c", BURST.format(count=count)])
        assert burst.wait(30) == 0
        receiver.spin_until(lambda: len(seqs) >= count, timeout_s=10)
        assert seqs == list(range(1, count + 1))
    finally:
        receiver.close()
