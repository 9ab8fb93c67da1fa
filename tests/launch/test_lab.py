"""The whole lab, end to end: `liquidlab launch lab` headless writes a video and stills."""

from __future__ import annotations

import imageio.v3 as iio
import pytest

pytestmark = [pytest.mark.timeout(180), pytest.mark.gl]


def test_the_lab_runs_headless_and_its_stills_show_the_poured_liquid(tmp_path, graph, headless_lab):
    result = headless_lab(
        "seconds:=7",
        "width:=320",
        "height:=240",
        f"out:={tmp_path / 'lab.mp4'}",
        f"stills:={tmp_path / 'still_%02d.png'}",
    )
    assert "[render]" in result.stdout and "simulated" in result.stdout  # live progress
    assert "wrote" in result.stdout and "lab.mp4" in result.stdout  # where the files are
    video = list(iio.imiter(tmp_path / "lab.mp4"))
    assert len(video) > 20 and video[0].shape[:2] == (240, 320)
    stills = sorted(tmp_path.glob("still_*.png"))
    assert len(stills) >= 2
    last = iio.imread(stills[-1])[..., :3].astype(int)
    red = (last[..., 0] > 150) & (last[..., 1] < 90) & (last[..., 2] < 90)
    assert red.sum() > 20  # the faucet's red liquid: the stream and the cup catching it
