"""Snapshot files: written whole, read back exactly, and refused when corrupt or foreign."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.runtime.snapshot import MAGIC, SnapshotFile, SnapshotRefused, digest, snapshot_file
from liquidlab.nodes.world.scene import load_scene, scene_to_dict


@pytest.fixture
def file(tmp_path) -> SnapshotFile:
    return SnapshotFile(tmp_path, "launch-a", "liquid", "liquid", "scene-1")


def test_a_liquid_model_read_back_runs_on_exactly_as_the_one_saved(file) -> None:
    spec = load_scene("launch/scenes/lab.toml")
    model = LiquidModel(spec)
    model.set_pose("cup", [0.16, 0.25, 0.0], [1.0, 0.0, 0.0, 0.0])  # under the faucet: particles, ripples
    for _ in range(240):
        model.step()
    file.save(model, model.tick)
    restored, tick = file.load()
    assert tick == model.tick == restored.tick
    for _ in range(120):  # the random generator, particles in flight and ripples all came back
        a, b = model.step(), restored.step()
        assert [(e.container, e.volume) for e in a] == [(e.container, e.volume) for e in b]
    assert [c.volume for c in model.containers()] == [c.volume for c in restored.containers()]
    assert model.ledger() == restored.ledger()
    np.testing.assert_array_equal(model.particles()[0], restored.particles()[0])
    ripples, restored_ripples = model.ripples("cup"), restored.ripples("cup")
    assert ripples is not None and restored_ripples is not None  # drops ripple the cup
    np.testing.assert_array_equal(ripples.heights, restored_ripples.heights)


def test_no_snapshot_is_none_and_the_newest_whole_save_is_read(file) -> None:
    assert file.load() is None
    for v in range(1, 4):
        file.save({"v": v}, 10 * v)
    assert sorted(p.name for p in file.folder.iterdir()) == ["liquid.0.snapshot", "liquid.1.snapshot"]
    again = SnapshotFile(file.folder, file.launch, file.name, file.kind, file.context)
    assert again.load() == ({"v": 3}, 30)
    again.save({"v": 4}, 40)  # a respawned node goes on numbering from what it read
    assert file.load() == ({"v": 4}, 40)


def test_a_save_cut_short_by_a_kill_leaves_the_one_before(file) -> None:
    file.save({"v": 1}, 10)
    file.save({"v": 2}, 20)
    newest = file.path
    newest.write_bytes(newest.read_bytes()[:-5])  # the second write, cut short
    assert SnapshotFile(file.folder, file.launch, file.name, file.kind, file.context).load() == ({"v": 1}, 10)


def test_arrays_read_back_are_aligned_and_writable(file) -> None:
    file.save({"a": np.arange(7, dtype=np.float32), "b": np.ones((3, 5))}, 1)
    state, _ = file.load()
    for array in state.values():
        assert array.flags.aligned and array.flags.writeable
        array += 1


@pytest.mark.parametrize(
    "other, reason",
    [
        (dict(launch="launch-b"), "foreign: launch is 'launch-a'"),
        (dict(context="scene-2"), "foreign: context is 'scene-1'"),
        (dict(kind="colour"), "foreign: kind is 'liquid'"),
    ],
)
def test_a_foreign_snapshot_is_refused_with_the_reason(file, other: dict, reason: str) -> None:
    file.save([1, 2, 3], 5)
    fields = dict(folder=file.folder, launch=file.launch, name=file.name, kind=file.kind, context=file.context)
    with pytest.raises(SnapshotRefused, match=reason):
        SnapshotFile(**(fields | other)).load()


def _corrupt(data: bytes, how: str) -> bytes:
    if how == "flipped":  # one bit of the pickle stream
        at = data.index(b"\n", len(MAGIC)) + 70
        return data[:at] + bytes([data[at] ^ 0x10]) + data[at + 1 :]
    if how == "truncated":
        return data[: len(data) - 7]
    if how == "header":
        return MAGIC + b"{not json\n" + data.split(b"\n", 2)[2]
    return b"PK\x03\x04" + data[4:]  # "magic": not a snapshot at all


@pytest.mark.parametrize(
    "how, reason",
    [
        ("flipped", "corrupt: crc32"),
        ("truncated", "corrupt: size: save 1 was cut short"),
        ("header", "unreadable header"),
        ("magic", "not a liquidlab snapshot"),
    ],
)
def test_a_corrupt_snapshot_is_refused_before_it_is_unpickled(file, monkeypatch, how: str, reason: str) -> None:
    file.save(np.arange(1000.0), 5)
    file.path.write_bytes(_corrupt(file.path.read_bytes(), how))
    monkeypatch.setattr(pickle, "loads", lambda *_: pytest.fail("unpickled a refused snapshot"))
    with pytest.raises(SnapshotRefused, match=reason) as refused:
        file.load()
    assert str(file.path) in str(refused.value)


def test_outside_a_launch_no_snapshot_is_kept() -> None:
    assert snapshot_file("liquid", "liquid", "c", env={}) is None
    inside = snapshot_file("liquid", "liquid", "c", env={"LIQUIDLAB_STATE_DIR": "s", "LIQUIDLAB_LAUNCH_ID": "x"})
    assert inside is not None and inside.launch == "x" and inside.path.name == "liquid.0.snapshot"


def test_the_context_digest_tells_scenes_apart() -> None:
    lab = scene_to_dict(load_scene("launch/scenes/lab.toml"))
    box = scene_to_dict(load_scene("launch/scenes/box.toml"))
    assert digest(lab) == digest(dict(reversed(list(lab.items())))) != digest(box)


def test_a_save_of_more_buffers_than_one_system_call_takes_is_written_whole(tmp_path) -> None:
    """``_write_all`` goes on past the IOV_MAX buffers one pwritev takes."""
    from liquidlab.nodes.runtime.snapshot import IOV_MAX, _write_all

    chunks = [bytes([k % 251]) * (k % 7) for k in range(3 * IOV_MAX + 5)]
    path = tmp_path / "many"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o600)
    try:
        assert _write_all(fd, chunks) == sum(map(len, chunks))
    finally:
        os.close(fd)
    assert path.read_bytes() == b"".join(chunks)
