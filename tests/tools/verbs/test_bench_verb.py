"""`liquidlab bench`: each case said as it starts and ends, each missed target said, and `--check`
exits 1 exactly when one was."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.timeout(120)


def test_check_exits_1_exactly_when_a_target_was_missed_and_each_case_is_said_as_it_runs(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "liquidlab.tools.cli", "bench", "scale", "--quick", "--check", "-o", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    missed = [line for line in result.stdout.splitlines() if line.startswith("missed: scale: ")]
    assert result.returncode == (1 if missed else 0), result.stdout + result.stderr
    assert "bench: running scale (quick) ..." in result.stderr and "| liquid tick / containers |" in result.stdout
    assert (tmp_path / "scale.json").exists() and (tmp_path / "scale.png").exists()
    lines = result.stderr.splitlines()
    cases = ("liquid tick / containers", "colour tick / containers", "colour tick / grid spacing", "4 subscribers")
    for case in cases:
        started = lines.index(f"bench:   {case} ...")
        assert re.fullmatch(rf"bench:   {re.escape(case)}: \d+ s", lines[started + 1]), lines[started : started + 2]
    assert [lines.index(f"bench:   {case} ...") for case in cases] == sorted(
        lines.index(f"bench:   {c} ...") for c in cases
    )
    assert lines[-1].startswith("bench: scale done in "), lines[-3:]
