"""The tracker's pure modules import no serial, ZeroMQ, msgpack or GL code."""

import ast
from pathlib import Path

import pytest

import liquidlab.nodes.tracker as tracker

PURE = ["protocol", "records", "rotation", "calibration", "motion", "device"]
FORBIDDEN = {"serial", "zmq", "msgpack", "moderngl", "glfw"}


@pytest.mark.parametrize("name", PURE)
def test_pure_module_imports(name):
    source = (Path(tracker.__file__).parent / f"{name}.py").read_text()
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            imported.add(node.module.split(".")[0])
    assert not imported & FORBIDDEN, f"{name}.py imports {sorted(imported & FORBIDDEN)}"
