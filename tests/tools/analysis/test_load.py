"""The analysis API: numpy series per topic, the scene, and no plotting or GL imported until asked."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from liquidlab.tools.analysis import open_run

pytestmark = pytest.mark.timeout(60)


def test_series_hold_every_container_and_ledger_value(liquid_run):
    path, truth = liquid_run
    with open_run(path) as run:
        c, ledger = run.series("/liquid/containers"), run.series("/liquid/ledger")
        assert len(c) == len(truth["states"]) and np.all(np.diff(c.t) > 0)
        assert c.names("containers") == sorted(s["name"] for s in truth["states"][0])
        cup = np.array([[s for s in row if s["name"] == "cup"][0]["volume"] for row in truth["states"]])
        np.testing.assert_array_equal(c["containers.cup.volume"], cup)
        assert c["containers.cup.base"].shape == (len(c), 3)
        np.testing.assert_array_equal(ledger["imbalance"], [row["imbalance"] for row in truth["ledgers"]])
        assert run.scene().containers == truth["scene"].containers
        assert run.at("/liquid/containers", 0.5).tick == 60
        with pytest.raises(KeyError, match="no column 'nope'"):
            c["nope"]


def test_importing_the_analysis_api_imports_no_plotting_or_gl():
    code = ("import sys, liquidlab.tools.analysis as a; "
            "print([m for m in ('matplotlib', 'pyvista', 'vtk', 'moderngl') if m in sys.modules])")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"
