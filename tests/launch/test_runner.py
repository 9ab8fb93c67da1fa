"""The supervisor with real processes: output, logs, respawn, required, shutdown, orphans."""

from __future__ import annotations

import io
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from liquidlab.launch.description import Entry, Plan, Supervision
from liquidlab.launch.runner import Runner, default_log_dir

pytestmark = pytest.mark.timeout(60)

# A child that ignores SIGINT and SIGTERM: ignored signals survive exec, so `sleep` ignores them.
STUBBORN = """
[[process]]
name = "stubborn"
cmd = ["sh", "-c", "trap '' INT TERM; echo ready; exec sleep 60"]
"""


def polite(name: str) -> str:
    """A child that says when it is stopped, and leaves a background sleep in its group."""
    return f"""
[[process]]
name = "{name}"
cmd = ["sh", "-c", "trap 'echo stopping; exit 0' INT TERM; echo ready; sleep 60 & wait"]
"""


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_output_is_prefixed_unbuffered_and_logged(launch, tmp_path: Path) -> None:
    run = launch("""
[[process]]
name = "talker"
cmd = ["sh", "-c", "echo hello; echo oops >&2; printf partial"]
[[process]]
name = "env"
cmd = ["sh", "-c", "echo graph=$LIQUIDLAB_GRAPH unbuffered=$PYTHONUNBUFFERED"]
[[process]]
name = "py"
cmd = ["$(python)", "-c", "import time; print('early'); time.sleep(60)"]
""")
    log_dir = Path(run.expect(r"^\[launch\] logging to (.+)$")[1])
    run.expect(r"^\[py\] early$")  # printed without flush, while the child still runs
    run.signal(signal.SIGINT)
    code, out = run.finish()
    assert code == 0
    for line in ("[talker] hello", "[talker] oops", "[talker] partial", f"[env] graph={run.graph} unbuffered=1"):
        assert line in out.splitlines()
    assert log_dir.parent == tmp_path / "logs"
    talker = (log_dir / "talker.log").read_text()
    assert "hello\noops\npartial\n--- exited with code 0\n" in talker
    assert {p.name for p in log_dir.iterdir()} == {"talker.log", "env.log", "py.log", "state"}


def test_a_burst_of_output_arrives_whole(launch, tmp_path: Path) -> None:
    # Unbuffered, the launcher's stdout is raw, and a write cut short by SIGCHLD once lost
    # the rest of its chunk.
    run = launch('[[process]]\nname = "counter"\ncmd = ["seq", "1", "50000"]\n', env={"PYTHONUNBUFFERED": "1"})
    code, out = run.finish()
    lines = [line for line in out.splitlines() if line.startswith("[counter] ")]
    assert code == 0
    assert lines == [f"[counter] {i}" for i in range(1, 50001)]
    log = next((tmp_path / "logs").iterdir()) / "counter.log"
    assert log.read_text().splitlines()[1:-1] == [str(i) for i in range(1, 50001)]


def test_what_an_exited_child_leaves_in_its_group_is_stopped(launch) -> None:
    run = launch('[[process]]\nname = "leaver"\ncmd = ["sh", "-c", "sleep 30 & echo bye"]\n')
    code, out = run.finish(timeout=5.0)
    assert code == 0 and "[leaver] bye" in out
    assert run.wait_gone(3.0) == []


def test_respawn_after_sigkill_with_back_off(launch) -> None:
    run = launch("""
[[process]]
name = "worker"
cmd = ["sh", "-c", "exec sleep 60"]
respawn = true
respawn_delay = 0.2
respawn_max_delay = 0.5
""")
    pid = int(run.expect(r"worker: started \(pid (\d+)\)")[1])
    for delay in ("0.2", "0.4", "0.5"):
        os.kill(pid, signal.SIGKILL)
        killed = time.monotonic()
        run.expect(rf"worker: respawning in {delay} s")
        new = int(run.expect(r"worker: started \(pid (\d+)\)", timeout=2.0)[1])
        took = time.monotonic() - killed
        assert new != pid and alive(new) and not alive(pid)
        assert float(delay) * 0.9 <= took < 2.0
        pid = new
    run.signal(signal.SIGINT)
    assert run.finish()[0] == 0


@pytest.mark.parametrize("required", [False, True])
def test_respawn_stops_after_max_retries(launch, required: bool) -> None:
    run = launch(
        f"""
[[process]]
name = "flaky"
cmd = ["sh", "-c", "echo try; exit 4"]
respawn = true
respawn_delay = 0.2
respawn_max_retries = 2
required = {str(required).lower()}
"""
        + ("" if not required else polite("bystander"))
    )  # ready well before the 0.6 s of retries
    code, out = run.finish()
    assert code == 1  # it ended by itself, and badly
    assert out.count("[flaky] try") == 3
    assert out.count("respawning") == 2
    assert ("flaky is required: stopping the launch" in out) == required
    assert ("[bystander] stopping" in out) == required


@pytest.mark.parametrize("exit_code, launch_code", [(0, 0), (3, 1)])
def test_required_exit_stops_the_launch(launch, exit_code: int, launch_code: int) -> None:
    run = launch(
        polite("bystander")
        + f"""
[[process]]
name = "boss"
cmd = ["sh", "-c", "sleep 0.5; exit {exit_code}"]
required = true
"""
    )
    run.expect(r"^\[bystander\] ready$")
    code, out = run.finish()
    assert code == launch_code
    assert f"boss: exited with code {exit_code}" in out
    assert "boss is required: stopping the launch" in out
    assert "[bystander] stopping" in out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_stop_in_reverse_start_order(launch, sig: int) -> None:
    run = launch(polite("first") + polite("second") + polite("third"))
    run.expect_all([rf"^\[{name}\] ready$" for name in ("first", "second", "third")])
    run.signal(sig)
    code, out = run.finish()
    assert code == 0
    exits = [line.split()[1].rstrip(":") for line in out.splitlines() if "exited with code 0" in line]
    assert exits == ["third", "second", "first"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stop_escalates_to_sigterm_then_sigkill(launch, sig: int) -> None:
    run = launch(polite("polite") + STUBBORN, "--sigterm-timeout", "0.4", "--sigkill-timeout", "0.4")
    run.expect_all([r"^\[polite\] ready$", r"^\[stubborn\] ready$"])
    asked = time.monotonic()
    run.signal(sig)
    run.expect(r"stubborn: still running, sending SIGTERM")
    run.expect(r"stubborn: still running, sending SIGKILL")
    run.expect(r"stubborn: killed by SIGKILL")
    assert 0.7 <= time.monotonic() - asked < 5.0
    run.expect(r"^\[polite\] stopping$")  # stopped after the one started later
    assert run.finish()[0] == 0


def test_second_signal_kills_at_once(launch) -> None:
    run = launch(STUBBORN, "--sigterm-timeout", "30")
    run.expect(r"^\[stubborn\] ready$")
    run.signal(signal.SIGINT)
    run.expect(r"SIGINT: stopping")
    asked = time.monotonic()
    run.signal(signal.SIGINT)
    code, out = run.finish(timeout=5.0)
    assert time.monotonic() - asked < 3.0
    assert "SIGINT again: killing what is left" in out
    assert "stubborn: killed by SIGKILL" in out


def test_no_orphans_when_the_launcher_is_killed(launch) -> None:
    run = launch(
        STUBBORN
        + polite("polite")
        + """
[[process]]
name = "parent"
cmd = ["sh", "-c", "sleep 60 & sleep 60 & echo ready; wait"]
[[process]]
name = "phoenix"
cmd = ["sh", "-c", "echo ready; exec sleep 60"]
respawn = true
respawn_delay = 0.1
""",
        "--sigkill-timeout",
        "1",
    )
    run.expect_all([rf"^\[{name}\] ready$" for name in ("stubborn", "polite", "parent", "phoenix")])
    before = run.pids()
    # the launcher, four children, and the sleeps of parent (two) and polite (one)
    assert len(before) >= 8
    run.proc.kill()
    run.proc.wait(timeout=5)
    assert run.wait_gone(5.0) == []


def test_a_command_that_cannot_start_is_reported(launch) -> None:
    run = launch("""
[[process]]
name = "ghost"
cmd = ["liquidlab-no-such-command"]
required = true
""")
    code, out = run.finish()
    assert code == 1
    assert "ghost: cannot start 'liquidlab-no-such-command'" in out


def _entry(name: str, kind: str | None, script: str, **sup) -> Entry:
    return Entry(name, kind, (sys.executable, "-c", script), {}, Supervision(**sup))


def _run(tmp_path: Path, *entries: Entry, **options) -> tuple[int, str]:
    out = io.BytesIO()
    runner = Runner(Plan(tmp_path, "", {}, entries), "g", tmp_path, out=out, **options)
    return runner.run(), out.getvalue().decode()


@pytest.mark.parametrize(
    "runs_for, stable_s, delays",
    [
        # quick failures: the delay doubles (a run is an interpreter's start-up, 1 s leaves room for a
        # loaded machine and this VM's stalls of ~100 ms)
        (0.0, 1.0, ["0.1", "0.2", "0.4"]),
        (0.4, 0.3, ["0.1", "0.1", "0.1"]),  # runs longer than stable_s: back to the first delay
    ],
)
def test_back_off_resets_after_a_stable_run(
    tmp_path: Path, runs_for: float, stable_s: float, delays: list[str]
) -> None:
    child = _entry(
        "child",
        None,
        f"import time, sys; time.sleep({runs_for}); sys.exit(1)",
        respawn=True,
        respawn_delay=0.1,
        respawn_max_retries=3,
    )
    code, out = _run(tmp_path, child, stable_s=stable_s)
    assert code == 1
    assert re.findall(r"respawning in ([\d.]+) s", out) == delays


def test_a_hub_that_never_answers_stops_the_launch(tmp_path: Path) -> None:
    hub = _entry("hub", "hub", "import time; time.sleep(60)", required=True)
    node = _entry("node", "liquid", "print('should not run')")
    started = time.monotonic()
    code, out = _run(tmp_path, hub, node, hub_running=lambda graph: False, hub_timeout=0.3, sigterm_timeout=0.5)
    assert code == 1 and time.monotonic() - started < 5.0
    assert "the hub did not answer within 0.3 s: stopping" in out
    assert "should not run" not in out and "node: started" not in out
    assert "hub: killed by SIGINT" in out


def test_nodes_wait_for_a_new_hub(tmp_path: Path) -> None:
    marker = tmp_path / "hub-up"
    hub = _entry(
        "hub",
        "hub",
        f"import pathlib, time; time.sleep(0.4); pathlib.Path({str(marker)!r}).touch(); time.sleep(0.6)",
        required=True,
    )
    node = _entry("node", "liquid", f"import os; print('hub seen', os.path.exists({str(marker)!r}))")
    code, out = _run(tmp_path, hub, node, hub_running=lambda graph: marker.exists())
    assert code == 0
    assert "[node] hub seen True" in out


def test_a_running_hub_is_used_not_started(tmp_path: Path) -> None:
    hub = _entry("hub", "hub", "print('second hub')", required=True)
    node = _entry("node", "liquid", "print('node ran')")
    code, out = _run(tmp_path, hub, node, hub_running=lambda graph: True)
    assert code == 0
    assert "a hub already runs in graph 'g': using it" in out
    assert "second hub" not in out and "[node] node ran" in out


def test_log_dirs_are_new_each_time(tmp_path: Path) -> None:
    env = {"LIQUIDLAB_LOG_DIR": str(tmp_path)}
    first, second = default_log_dir(env), default_log_dir(env)
    assert first != second and first.parent == second.parent == tmp_path
    assert first.is_dir() and second.is_dir()


def test_nice_lowers_the_child_priority_below_the_launchers(tmp_path: Path) -> None:
    child = _entry("child", None, "import os; print('nice', os.nice(0))", nice=7)
    plain = _entry("plain", None, "import os; print('nice', os.nice(0))")
    code, out = _run(tmp_path, plain, child)
    own = os.nice(0)
    assert code == 0
    assert re.search(rf"\[child\] nice {own + 7}\b", out) and re.search(rf"\[plain\] nice {own}\b", out), out


# A child that fails on its first two runs (a signal, a crash) and ends well on its third: a
# file in the log folder counts its runs.
_THIRD_RUN_ENDS = """
import os, pathlib, signal, sys
runs = pathlib.Path(os.environ["LIQUIDLAB_STATE_DIR"]) / "runs"
n = len(runs.read_text()) if runs.exists() else 0
runs.write_text("x" * (n + 1))
if n == 0:
    os.kill(os.getpid(), signal.SIGKILL)
if n == 1:
    raise RuntimeError("a crash")
print("ended by the user", flush=True)
"""


def test_on_failure_respawns_a_kill_and_a_crash_and_a_clean_exit_ends_the_launch(tmp_path: Path) -> None:
    child = _entry("child", "liquid", _THIRD_RUN_ENDS, required=True, respawn="on-failure", respawn_delay=0.05)
    other = _entry("other", None, "import time; time.sleep(60)")
    started = time.monotonic()
    code, out = _run(tmp_path, child, other, sigterm_timeout=0.5)
    assert code == 0 and time.monotonic() - started < 20
    assert "child: killed by SIGKILL" in out and "child: exited with code 1" in out
    assert len(re.findall(r"child: respawning in", out)) == 2
    assert "[child] ended by the user" in out and "child is required: stopping the launch" in out
    assert "other: killed by SIGINT" in out


@pytest.mark.parametrize(
    "script, how",
    [
        ("import sys; sys.exit(2)", "exited with code 2"),
        ("import os, signal; os.kill(os.getpid(), signal.SIGTERM)", "killed by SIGTERM"),
    ],
)
def test_on_failure_leaves_bad_input_and_a_stop_request_alone(tmp_path: Path, script: str, how: str) -> None:
    child = _entry("child", None, script, respawn="on-failure", respawn_delay=0.05)
    code, out = _run(tmp_path, child)
    assert f"child: {how}" in out and "respawning" not in out


def test_children_get_a_private_state_folder_and_the_launch_id(tmp_path: Path) -> None:
    show = "import os; print('state', os.environ['LIQUIDLAB_STATE_DIR'], os.environ['LIQUIDLAB_LAUNCH_ID'])"
    code, out = _run(tmp_path, _entry("a", None, show), _entry("b", None, show))
    states = re.findall(r"\] state (\S+) (\S+)$", out, re.M)
    assert code == 0 and len(states) == 2 and states[0] == states[1]
    assert Path(states[0][0]) == tmp_path / "state" and len(states[0][1]) == 16
    assert (tmp_path / "state").stat().st_mode & 0o777 == 0o700
