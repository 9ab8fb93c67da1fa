"""The stress suite: its helper module ``stress_lab`` is imported by name from this folder.

The suite runs under ``--import-mode=importlib`` (pyproject.toml), which puts no test folder on
``sys.path``; this folder is added so that ``from stress_lab import ...`` works however pytest
is started.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
