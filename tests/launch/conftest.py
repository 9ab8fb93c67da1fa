"""Fixtures for launch tests: a real launcher process, read line by line, always cleaned up."""

from __future__ import annotations

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from liquidlab.launch.runner import child_setup
from liquidlab.nodes.runtime.graph import runtime_root

# The verb as `liquidlab launch` runs it, without the start-up time of the whole CLI.
VERB = """
import argparse, sys
from liquidlab.tools.verbs import launch
parser = argparse.ArgumentParser(prog="liquidlab launch")
launch.add_arguments(parser)
sys.exit(launch.main(parser.parse_args()))
"""
TAG = "LIQUIDLAB_TEST_TAG"


def tagged_pids(tag: str) -> list[int]:
    """Every live process whose environment carries ``TAG=tag`` (children inherit it)."""
    needle = f"{TAG}={tag}".encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if needle in environ.split(b"\0") and state != "Z":
            pids.append(int(entry.name))
    return pids


def wait_gone(tag: str, timeout: float) -> list[int]:
    """Wait until no tagged process is left; return those still alive at the timeout."""
    deadline = time.monotonic() + timeout
    while (left := tagged_pids(tag)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return left


class Launch:
    """A launcher process whose stdout lines are collected by a reader thread."""

    def __init__(self, cmd: list[str], env: dict[str, str], tag: str) -> None:
        self.tag, self.graph = tag, env["LIQUIDLAB_GRAPH"]
        self.proc = subprocess.Popen(
            cmd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            text=True,
            preexec_fn=child_setup(os.getpid()),
        )  # dies with pytest
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def expect(self, pattern: str, timeout: float = 5.0) -> re.Match[str]:
        """Read lines until one matches ``pattern``; fail with the output seen so far."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                line = None
            if line is None:
                raise AssertionError(f"no line matching {pattern!r}; output:\n" + "\n".join(self.seen))
            self.seen.append(line)
            if match := re.search(pattern, line):
                return match

    def expect_all(self, patterns: list[str], timeout: float = 5.0) -> None:
        """Wait until every pattern has matched some line, in any order."""
        deadline = time.monotonic() + timeout
        left = [p for p in patterns if not any(re.search(p, line) for line in self.seen)]
        while left:
            line = self.expect("|".join(f"(?:{p})" for p in left), max(0.0, deadline - time.monotonic()))
            left = [p for p in left if not re.search(p, line[0])]

    def finish(self, timeout: float = 10.0) -> tuple[int, str]:
        """Wait for the launcher to exit; return its code and the rest of its stdout."""
        code = self.proc.wait(timeout=timeout)
        while (line := self.lines.get(timeout=timeout)) is not None:
            self.seen.append(line)
        return code, "\n".join(self.seen)

    def pids(self) -> list[int]:
        """Every live process of this test's launches: launchers, reapers, children, theirs."""
        return tagged_pids(self.tag)

    def wait_gone(self, timeout: float) -> list[int]:
        """Wait until :meth:`pids` is empty; return what is still alive at the timeout."""
        return wait_gone(self.tag, timeout)

    def signal(self, sig: int) -> None:
        """Send a signal to the launcher alone (its children are in groups of their own)."""
        os.kill(self.proc.pid, sig)


@pytest.fixture
def launch(tmp_path: Path) -> Iterator:
    """Start ``liquidlab launch`` on a description text; kill everything it left at the end.

    ``cli=True`` runs it through ``python -m liquidlab.tools.cli``, as a user would.
    """
    started: list[Launch] = []
    tag = uuid.uuid4().hex

    def start(text: str, *args: str, env: dict[str, str] | None = None, cli: bool = False) -> Launch:
        path = tmp_path / f"launch{len(started)}.toml"
        path.write_text(text)
        full_env = {
            **os.environ,
            TAG: tag,
            "LIQUIDLAB_LOG_DIR": str(tmp_path / "logs"),
            "LIQUIDLAB_GRAPH": f"test-{tag[:8]}",
            **(env or {}),
        }
        head = ["-m", "liquidlab.tools.cli", "launch"] if cli else ["-c", VERB]
        started.append(Launch([sys.executable, *head, str(path), *args], full_env, tag))
        return started[-1]

    yield start
    for item in started:
        if item.proc.poll() is None:
            item.proc.kill()
        item.proc.wait(timeout=5)
    for pid in tagged_pids(tag):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not wait_gone(tag, 5.0)
    shutil.rmtree(runtime_root() / f"test-{tag[:8]}", ignore_errors=True)


@pytest.fixture
def headless_lab(tmp_path: Path):
    """``headless_lab(*args, timeout=s)``: `liquidlab launch lab ARGS` as a user runs it with
    no display (headless, the scripted demo), logs in the test's folder; its CompletedProcess,
    checked to have exited 0."""

    def run(*args: str, timeout: float = 150) -> subprocess.CompletedProcess:
        env = {**os.environ, "LIQUIDLAB_LOG_DIR": str(tmp_path / "logs")}
        env.pop("DISPLAY", None)
        argv = [sys.executable, "-m", "liquidlab.tools.cli", "launch", "lab", *args]
        result = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=timeout)
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
        return result

    return run
