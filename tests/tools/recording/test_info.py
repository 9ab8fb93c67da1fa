"""`info` on clean, truncated and bad files; `--json`; `--repair` gives back an indexed file."""

from __future__ import annotations

import json

import pytest

from liquidlab.tools.recording import Recording

pytestmark = pytest.mark.timeout(60)


def test_info_json_has_duration_topics_counts_rates_and_gaps(lab, tmp_path, synthetic):
    synthetic(tmp_path / "s.mcap", n=100, period_s=0.01)
    result = lab.run_verb("info", str(tmp_path / "s.mcap"), "--json")
    assert result.returncode == 0, result.stdout
    info = json.loads(result.stdout)
    assert info["duration_s"] == pytest.approx(1.0, abs=1e-6) and info["messages"] == 111
    pose, view = info["topics"]["/input/pose"], info["topics"]["/render/view"]
    assert (pose["type"], pose["count"], pose["gaps"]) == ("Pose", 100, 0)
    assert pose["rate_hz"] == pytest.approx(100.0, rel=1e-6) and view["latched"] and not pose["latched"]
    assert not info["truncated"] and info["drops"]["total"] == 0


def test_info_reads_a_truncated_file_and_repairs_it(lab, tmp_path, synthetic):
    from liquidlab.tools.recording import RecordingWriter

    recorded = synthetic(tmp_path / "s.mcap", n=3000, period_s=0.001, particles_every=3001)
    cut = tmp_path / "cut.mcap"
    w = RecordingWriter(cut, chunk_size=1 << 30)
    for i, frames in enumerate(recorded):
        w.add(frames, 10**18 + i * 10**6)
        if i % 1000 == 999:
            w.flush()  # three complete chunks; the rest only in memory when the writer "dies"
    w._file.flush()
    cut.write_bytes(cut.read_bytes() + b"\x06garbage")  # a record cut short after the last chunk
    result = lab.run_verb("info", str(cut), "--repair", str(tmp_path / "fixed.mcap"))
    assert result.returncode == 0, result.stdout
    assert "last complete chunk" in result.stdout and "messages:    3000" in result.stdout
    with Recording(tmp_path / "fixed.mcap") as rec:
        assert not rec.truncated and [m.frames for m in rec.messages()] == recorded[:3000]


def test_info_on_a_bad_file_exits_2_naming_it(lab, tmp_path):
    (tmp_path / "bad.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 40)
    result = lab.run_verb("info", str(tmp_path / "bad.mcap"))
    assert result.returncode == 2 and "bad.mcap" in result.stdout
    assert lab.run_verb("info", str(tmp_path / "none.mcap")).returncode == 2
