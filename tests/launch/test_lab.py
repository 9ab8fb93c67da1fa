"""The whole lab on a terminal: `liquidlab launch lab` headless shows a bar of its frames (its
video, stills and output without a terminal: `test_lab_picture.py`)."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.timeout(180), pytest.mark.gl]


def test_on_a_terminal_the_headless_lab_shows_a_bar_of_its_frames_to_the_last(tmp_path, graph):
    """Stdout a terminal (a pty 120 columns wide): a tqdm bar of the frames the run writes,
    2 s at 60 fps, with its ETA, drawn to 120 of 120; the nodes' lines print above it."""
    import fcntl
    import os
    import pty
    import select
    import struct
    import subprocess
    import sys
    import termios

    env = {**os.environ, "LIQUIDLAB_LOG_DIR": str(tmp_path / "logs")}
    env.pop("DISPLAY", None)
    argv = [sys.executable, "-m", "liquidlab.tools.cli", "launch", "lab", "seconds:=2", "width:=160", "height:=120"]
    argv += [f"out:={tmp_path / 'lab.mp4'}", "stills:="]
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 120, 0, 0))
    shown = b""
    try:
        proc = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL, stdout=slave, stderr=subprocess.STDOUT)
        while proc.poll() is None or select.select([master], [], [], 0.2)[0]:
            if select.select([master], [], [], 0.2)[0]:
                shown += os.read(master, 65536)
        assert proc.returncode == 0, shown.decode(errors="replace")[-3000:]
    finally:
        os.close(master)
        os.close(slave)
    text = shown.decode(errors="replace")
    assert "[render]" in text and "frame 120/120" in text and "%|" in text, text[-3000:]
    assert "<00:00" in text  # the ETA, run out at the end
