"""The `liquidlab` verbs against a running graph (real processes), and their exit statuses."""

from __future__ import annotations

import itertools
import json
import time

import msgpack
import pytest
import zmq

from liquidlab.messages import REGISTRY
from liquidlab.nodes.runtime import graph as g

pytestmark = pytest.mark.timeout(90)

#: The verbs of DESIGN.md 2.1.
CONTRACT = {"run", "launch", "record", "play", "info", "analyze", "bench", "node list", "node info", "msg list"}
CONTRACT |= {"msg show"} | {f"topic {v}" for v in ("list", "echo", "hz", "bw", "info", "pub")}
PUB_POSE = ("topic", "pub", "/input/pose", "Pose")


def test_every_verb_has_help(procs, capsys):
    from liquidlab.tools.cli import main, verb_modules

    assert CONTRACT <= {m.NAME for m in verb_modules()}
    for module in verb_modules():  # in this process: argparse's help is the same, without a start each
        with pytest.raises(SystemExit) as exited:
            main([*module.NAME.split(), "--help"])
        assert exited.value.code == 0 and "usage: liquidlab " + module.NAME in capsys.readouterr().out, module.NAME
    result = procs.cli("--help")  # and the installed entry point, once
    assert result.returncode == 0 and "usage:" in result.stdout


def test_msg_list_and_show(procs):
    listed = procs.cli("msg", "list", "--json")
    assert {m["type"] for m in json.loads(listed.stdout)} == set(REGISTRY)
    schema = json.loads(procs.cli("msg", "show", "Pose", "--json").stdout)
    assert schema["title"] == "Pose" and set(schema["required"]) == {"target", "position", "orientation"}
    assert procs.cli("msg", "show", "Nope").returncode == 2


def test_pub_then_echo_round_trip_with_json_and_field(procs, graph, wait):
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    echo = procs.start("topic", "echo", "/input/pose", "-n", "2", "--json")
    time.sleep(1.0)
    pub = procs.cli(
        "topic",
        "pub",
        "/input/pose",
        "Pose",
        '{"target": "cup", "position": [1, 2, 3], "orientation": [1, 0, 0, 0]}',
        "--times",
        "2",
        "--rate",
        "20",
    )
    assert pub.returncode == 0, pub.stderr
    out, _ = echo.communicate(timeout=10)
    lines = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(lines) == 2 and lines[0]["position"] == [1.0, 2.0, 3.0] and lines[1]["header"]["seq"] == 2


@pytest.mark.parametrize(
    "args, text",
    [
        (
            (*PUB_POSE, '{"target": "cup", "position": [1, 2], "orientation": [1, 0, 0, 0]}'),
            "position: expected a list of 3 numbers",
        ),
        (("topic", "pub", "/input/pose", "Nope", "{}"), "unknown message type 'Nope'"),
        ((*PUB_POSE, "{not json"), "Expecting property name"),
        (("run", "talker", "--param", "rate=fast"), "parameter 'rate': 'fast' is not a float"),
        (("run", "talker", "--param", "speed=1"), "parameter 'speed': unknown parameter"),
        (("run", "nosuchnode"), "unknown node 'nosuchnode'"),
        (("run", "talker", "--remap", "nocolon"), "expected FROM:=TO"),
        (
            (*PUB_POSE, '{"target": "cup", "positon": [0, 0, 0], "orientation": [1, 0, 0, 0]}'),
            "positon: unknown field (the fields: header, target, position, orientation)",
        ),
        ((*PUB_POSE, '{"target": 5}'), "target: Expected `str`, got `int`"),
        (("topic", "pub", "/input/pose", "Clock", '{"stamp": 1}'), "/input/pose carries Pose, not Clock"),
        (("topic", "hz", "/input/pose", "--window", "-1"), "--window: -1 is not > 0"),
        (("topic", "hz", "/input/pose", "--window", "0"), "--window: 0 is not > 0"),
        (("topic", "type", "/nope"), "'/nope' is neither in the graph nor a declared topic"),
        (("topic", "find", "Nope"), "unknown message type 'Nope'"),
        (("launch", "lab", "seconds:=abc"), "render: parameter 'seconds': 'abc' is not a float"),
        (("analyze", "no-such.mcap", "-o", "never-made"), "no-such.mcap"),
    ],
)
def test_bad_input_exits_2_naming_the_problem_and_starts_nothing(procs, graph, args, text, tmp_path):
    result = procs.cli(*args, cwd=tmp_path)
    assert result.returncode == 2, result
    assert text in result.stderr
    assert not g.hub_running(graph)
    assert not list(tmp_path.iterdir()), "nothing is created"


def test_version_and_the_types_of_declared_topics_without_a_graph(procs, graph):
    assert procs.cli("--version").stdout.startswith("liquidlab 0.")
    typed = procs.cli("topic", "type", "/colour/surface/tank")
    assert typed.returncode == 0 and typed.stdout.strip() == "SurfaceColour"
    assert not g.hub_running(graph)


def test_pub_shows_what_it_sent_and_node_list_names_the_hub_and_topic_find_and_type(procs, graph, wait):
    procs.start("run", "talker", "--param", "rate=20")
    wait(lambda: g.hub_running(graph))
    wait(lambda: "talker" in procs.cli("node", "list").stdout)
    listed = json.loads(procs.cli("node", "list", "--json").stdout)
    assert {"hub", "talker"} <= {n["name"] for n in listed}
    assert [n["pid"] for n in listed if n["name"] == "hub"] == [g.hub_pid(graph)]
    assert procs.cli("topic", "find", "Pose").stdout.split() == ["/input/pose"]
    assert procs.cli("topic", "type", "/input/pose").stdout.strip() == "Pose"
    fields = '{"target": "cup", "position": [1, 2, 3], "orientation": [1, 0, 0, 0]}'
    pub = procs.cli("topic", "pub", "/input/pose", "Pose", fields, "--once", "--wait", "0")
    assert pub.returncode == 0, pub.stderr
    assert pub.stdout.startswith("publishing #1: Pose {") and '"position": [1.0, 2.0, 3.0]' in pub.stdout
    echo = procs.cli("topic", "echo", "/nope", "--timeout", "4")
    assert echo.returncode == 1 and "no node publishes /nope (published: /input/pose)" in echo.stderr


def test_topic_hz_matches_the_rate_seen_by_a_subscriber(procs, graph, wait):
    procs.start("run", "talker", "--param", "rate=100")
    wait(lambda: g.hub_running(graph))
    listener = procs.start("topic", "echo", "/input/pose", "--json", "--field", "header.stamp")
    hz = procs.cli("topic", "hz", "/input/pose", "--duration", "4", "--window", "3", "--json")
    listener.kill()
    stamps = [int(s) for s in listener.stdout.read().split() if s.isdigit()]
    summary = json.loads(hz.stdout.splitlines()[-1])

    # independent figure: message count over 3 s of header stamps seen by another subscriber, the
    # window ending at whichever of its last second's stamps comes closest: `hz` stopped a moment
    # before the listener, and a stall of the talker (this VM's ~100 ms: 3 % of the window) in
    # between would be in one window and not the other
    def over_3_s(end):
        kept = [s for s in stamps if end - 3e9 <= s <= end]
        return (len(kept) - 1) / ((kept[-1] - kept[0]) / 1e9)

    references = [over_3_s(end) for end in stamps if end >= stamps[-1] - 1e9]
    reference = min(references, key=lambda r: abs(r - summary["rate_hz"]))
    assert summary["gaps"] == 0
    # The talker's timer rate wanders on a loaded machine and the two windows differ slightly;
    # the exact figure is checked with fixed publish times in the test below.
    assert abs(summary["rate_hz"] - reference) / reference < 0.03, (summary["rate_hz"], reference)


def test_topic_hz_and_bw_count_without_decoding_payloads(procs, graph, wait):
    """Valid envelopes with undecodable payloads still count: the tools read frames 0-1 only."""
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    hz = procs.start("topic", "hz", "/x/raw", "--duration", "3", "--json")
    bw = procs.start("topic", "bw", "/x/raw", "--duration", "3", "--json")
    time.sleep(1.2)
    t0 = time.time_ns()
    # 100 Hz in publisher time, one message lost (a gap)
    _send_raw(graph, [seq for seq in range(1, 101) if seq != 50], lambda seq: t0 + seq * 10_000_000)
    hz_out, _ = hz.communicate(timeout=10)
    bw_out, _ = bw.communicate(timeout=10)
    hz_summary = json.loads(hz_out.splitlines()[-1])
    bw_summary = json.loads(bw_out.splitlines()[-1])
    assert hz_summary["received"] == 99 and hz_summary["gaps"] == 1
    assert hz_summary["rate_hz"] == pytest.approx(100.0, rel=1e-6)
    frame_bytes = 7 + len(msgpack.packb(["Pose", 1, "raw:1:z", 10, t0, 0])) + 12 + 1000
    assert bw_summary["bandwidth_Bps"] == pytest.approx(100.0 * frame_bytes, rel=0.01)


def test_topic_hz_forgets_a_publisher_that_went_silent(procs, graph, wait):
    """A publisher that stops (a node killed, then respawned under a new id) leaves the report
    once it has been silent for a window: the rate is the live publisher's, not the sum."""
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    hz = procs.start("topic", "hz", "/x/raw", "--duration", "6", "--window", "2", "--json")
    time.sleep(1.2)
    t0 = time.time_ns()
    _send_raw(graph, range(1, 101), lambda seq: t0 + seq * 10_000_000, publisher="old:1:a")
    # the new publisher sends until `hz` has made its last report, 100 Hz in publisher time
    _send_raw(
        graph,
        itertools.takewhile(lambda _: hz.poll() is None, itertools.count(1)),
        lambda seq: t0 + 10**10 + seq * 10_000_000,
        publisher="new:2:b",
    )
    reports = [json.loads(line) for line in hz.stdout.read().splitlines()]
    # both are counted while both are heard from (a report comes every second, and "old" stays
    # in the window for 2 s after its last message, "new" starting 0.3 s after that)
    assert any(r["publishers"] == 2 and r["rate_hz"] == pytest.approx(200.0, rel=1e-6) for r in reports), reports
    assert reports[-1]["publishers"] == 1, reports[-1]  # "old" last heard over 3 s before
    assert reports[-1]["rate_hz"] == pytest.approx(100.0, rel=1e-6)


def _send_raw(graph: str, seqs, t_pub_of, publisher: str = "raw:1:z") -> None:
    """Messages on /x/raw from a raw PUB, one for each of `seqs`, stamped `t_pub_of(seq)` (ns)
    as it is sent: valid envelopes, with a payload that is not msgpack."""
    sock = zmq.Context.instance().socket(zmq.PUB)
    sock.connect(g.endpoints(graph).publish)
    time.sleep(0.3)
    for seq in seqs:
        envelope = msgpack.packb(["Pose", 1, publisher, seq, t_pub_of(seq), 0])
        sock.send_multipart([b"/x/raw\x00", envelope, b"\xc1not msgpack", b"x" * 1000])
        time.sleep(0.002)
    sock.close(0)


def test_topic_delay_is_the_age_on_arrival_from_publish_times(procs, graph, wait):
    """Messages stamped 250 ms before they are sent arrive at least 250 ms old, and not much
    more (the path itself takes well under a second); the text report says the same."""
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    as_json = procs.start("topic", "delay", "/x/raw", "--duration", "3", "--json")
    as_text = procs.start("topic", "delay", "/x/raw", "--duration", "3")
    time.sleep(1.2)
    _send_raw(graph, range(1, 101), lambda seq: time.time_ns() - 250_000_000)
    delay = json.loads(as_json.communicate(timeout=10)[0].splitlines()[-1])["delay_ms"]
    assert 250.0 <= delay["min"] <= delay["p50"] < 1000.0, delay
    assert delay["p50"] <= delay["p99"] <= delay["max"]
    text = as_text.communicate(timeout=10)[0].splitlines()[-1]
    assert text.startswith("average delay: ") and "100 received, 0 lost" in text, text
    assert 250.0 <= float(text.split()[2]) < 1000.0


def test_node_info_and_topic_list(procs, graph, wait):
    procs.start("run", "talker", "--param", "rate=20")
    procs.start("run", "listener")
    wait(lambda: g.hub_running(graph))
    wait(lambda: "listener" in procs.cli("node", "list").stdout)
    topics = json.loads(procs.cli("topic", "list", "--json").stdout)
    pose = [t for t in topics if t["topic"] == "/input/pose"][0]
    assert pose["type"] == "Pose" and pose["publishers"] == 1 and pose["subscribers"] == 1
    info = json.loads(procs.cli("node", "info", "talker", "--json").stdout)
    assert info["params"]["rate"] == 20.0 and info["publishes"][0]["topic"] == "/input/pose"
    assert procs.cli("node", "info", "ghost").returncode == 2
    typed = procs.cli("topic", "list", "-t").stdout
    assert "/input/pose [Pose]" in typed


def test_ctrl_c_ends_a_repeating_pub_whose_hub_has_gone(procs, graph, wait):
    import signal

    hub = procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    pose = '{"target": "cup", "position": [0, 0.3, 0], "orientation": [1, 0, 0, 0]}'
    pub = procs.start(*PUB_POSE, pose, "--rate", "10", "--quiet")
    time.sleep(2.0)
    hub.kill()
    hub.wait(5)
    time.sleep(2.5)  # the pub has found the hub silent
    pub.send_signal(signal.SIGINT)
    assert pub.wait(5) == 130  # as a shell reports Ctrl-C, within the sockets' linger
