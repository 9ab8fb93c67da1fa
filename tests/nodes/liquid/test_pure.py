"""The liquid model's modules are pure: no zmq, msgpack, serial or GL imports."""

import subprocess
import sys

FORBIDDEN = ("zmq", "msgpack", "serial", "moderngl", "glfw")
MODULES = ("geometry", "level", "particles", "collide", "containers", "dipping", "ripples", "ledger", "model")


def test_pure_modules_import_no_transport_serial_or_gl():
    code = (
        "import sys\n"
        + "".join(f"import liquidlab.nodes.liquid.{m}\n" for m in MODULES)
        + "import liquidlab.launch.scene\n"
        + f"print(sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
