"""Single keys from a terminal without Enter (cbreak mode), restored on exit."""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def keys() -> Iterator[Callable[[], str | None]]:
    """Yields `read()`: the key pressed since the last call (arrows as escape sequences), or None.

    When stdin is not a terminal, `read()` always returns None.
    """
    if not sys.stdin.isatty():
        yield lambda: None
        return
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)

    def read() -> str | None:
        if not select.select([fd], [], [], 0)[0]:
            return None
        data = os.read(fd, 8).decode(errors="replace")
        return data if data.startswith("\x1b") else data[:1]

    try:
        yield read
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
