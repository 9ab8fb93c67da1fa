"""The file format as a plain MCAP reader sees it (recordings/README.md): no liquidlab needed to read it."""

from __future__ import annotations

import json

import msgpack
import pytest
from mcap.reader import make_reader

from liquidlab.messages import lookup
from liquidlab.tools.recording import Recording, RecordingError

pytestmark = pytest.mark.timeout(30)


def test_messages_are_the_wire_frames_with_json_schemas_and_times(tmp_path, synthetic):
    recorded = synthetic(tmp_path / "s.mcap", n=30)
    with open(tmp_path / "s.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        got = []
        for schema, channel, message in reader.iter_messages():
            frames = msgpack.unpackb(message.data)
            envelope = msgpack.unpackb(frames[1])
            assert channel.message_encoding == "msgpack" and channel.topic == frames[0][:-1].decode()
            assert (schema.encoding, schema.name) == ("jsonschema", envelope[0])
            assert json.loads(schema.data) == lookup(envelope[0]).json_schema()
            assert channel.metadata["type"] == envelope[0]
            assert channel.metadata["latched"] == ("true" if envelope[5] & 1 else "false")
            assert (message.publish_time, message.sequence) == (envelope[4], envelope[3])
            got.append(frames)
        assert got == recorded
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert summary.statistics.message_count == len(recorded)
    assert {"liquidlab.versions", "liquidlab.topics", "liquidlab.drops"} <= set(metadata)
    assert json.loads(metadata["liquidlab.topics"]["/input/pose"])["count"] == 30


def test_a_message_that_is_not_a_list_of_frames_is_reported_with_its_topic(tmp_path):
    from mcap.writer import Writer

    with open(tmp_path / "odd.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        channel = w.register_channel("/odd", "msgpack", 0)
        w.add_message(channel, log_time=1, publish_time=1, data=msgpack.packb({"not": "frames"}))
        w.finish()
    with (
        Recording(tmp_path / "odd.mcap") as rec,
        pytest.raises(RecordingError, match="/odd.*not an array of >= 3 frames"),
    ):
        list(rec.messages())


def test_sequence_gaps_per_publisher_are_written_into_the_drops_record(tmp_path):
    import numpy as np

    from liquidlab.messages import Pose, codec
    from liquidlab.tools.recording import RecordingWriter

    pose = Pose(target="cup", position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0]))
    w = RecordingWriter(tmp_path / "gaps.mcap")
    for publisher, seqs in (("a:1:x", [1, 2, 5, 6]), ("b:2:y", [1, 3])):  # 2 lost from a, 1 from b
        for seq in seqs:
            w.add(codec.encode("/input/pose", pose, publisher, seq, 10 + seq), 10 + seq)
    w.close()
    with Recording(tmp_path / "gaps.mcap") as rec:
        assert rec.drops == {"total": 3, "overflow": 0, "/input/pose": 3}
        assert rec.stats["/input/pose"].publishers == 2
