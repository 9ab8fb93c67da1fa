"""Exit statuses of the `liquidlab` command (DESIGN.md 2.1)."""

from enum import IntEnum


class ExitStatus(IntEnum):
    SUCCESS = 0
    ERROR = 1
    USAGE = 2
    CTRL_C = 130
