"""Static checks over the whole tree: ruff (lint and format), the import contracts and mypy,
with the rules and settings pyproject.toml selects."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ["messages", "nodes", "launch", "tools"]  # installed as liquidlab.<folder>
FOLDERS = [*PACKAGES, "tests"]
LINT_IMPORTS = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_ruff_is_clean(command):
    result = subprocess.run(
        [sys.executable, "-m", "ruff", *command, *FOLDERS], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]


@pytest.fixture
def package_tree(tmp_path) -> Path:
    """A folder holding the package as the install names it: liquidlab/{messages,nodes,...}
    as links to the repo's folders. Static tools read the import graph of one findable package,
    and the folders become liquidlab.* only through the install's package-dir mapping, which
    they cannot follow; the links give it to them on any clone, installed or not."""
    tree = tmp_path / "liquidlab"
    tree.mkdir()
    (tree / "__init__.py").touch()
    for folder in PACKAGES:
        (tree / folder).symlink_to(ROOT / folder, target_is_directory=True)
    return tmp_path


def test_imports_keep_the_contracts(package_tree):
    path = os.pathsep.join(filter(None, [str(package_tree), os.environ.get("PYTHONPATH")]))
    result = subprocess.run(
        [sys.executable, "-c", LINT_IMPORTS, "--no-cache", str(ROOT / "pyproject.toml")],
        cwd=package_tree,
        env={**os.environ, "PYTHONPATH": path},
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]


def test_mypy_is_clean(package_tree):
    result = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"), "-p", "liquidlab"],
        cwd=package_tree,
        env={**os.environ, "MYPYPATH": str(package_tree)},
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
