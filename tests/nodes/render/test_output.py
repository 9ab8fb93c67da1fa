"""Frame sinks: PNG sequences, MP4 through imageio-ffmpeg, and frame/time limits."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.nodes.render.output import FrameLimit, open_sink


def frames(n, h=48, w=64):
    out = []
    for k in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[:, : (k + 1) * 8] = (200, 40, 40)
        out.append(f)
    return out


def test_png_sequence_writes_numbered_files_with_the_pixels(tmp_path):
    from PIL import Image

    sink = open_sink(str(tmp_path / "out" / "frame_%04d.png"))
    for f in frames(3):
        sink.write(f)
    sink.close()
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "out" / "frame_0002.png")), frames(3)[2])


def test_mp4_holds_every_frame(tmp_path):
    import imageio.v2 as imageio

    path = tmp_path / "clip.mp4"
    sink = open_sink(str(path), fps=30)
    for f in frames(5):
        sink.write(f)
    sink.close()
    # Not list(reader): its length hint is infinite for streams, which list() tries to reserve.
    got = [frame for frame in imageio.get_reader(str(path))]
    assert len(got) == 5 and got[0].shape == (48, 64, 3)
    # Lossy, but the red band's width survives.
    assert got[4][:, :36, 0].mean() > 150 and got[4][:, 44:, 0].mean() < 60


def test_limits_stop_after_frames_or_seconds():
    limit = FrameLimit(frames=3)
    assert [limit.take() for _ in range(5)] == [True, True, True, False, False]
    timed = FrameLimit(seconds=0.0)
    assert timed.take() is False
    assert FrameLimit().take() and not FrameLimit().done()


def test_bad_outputs_are_named(tmp_path):
    with pytest.raises(ValueError, match="out"):
        open_sink(str(tmp_path / "frames.txt"))
    with pytest.raises(ValueError, match="pattern"):
        open_sink(str(tmp_path / "frame.png"))
    sink = open_sink(str(tmp_path / "f_%d.png"))
    with pytest.raises(ValueError, match="frame"):
        sink.write(np.zeros((4, 4), np.uint8))
