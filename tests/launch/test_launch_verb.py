"""The ``launch`` verb (tools/verbs/launch.py): exit codes, --show-args, --print, bad input."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import pytest

from liquidlab.nodes.runtime.graph import hub_running
from liquidlab.tools.verbs import launch as verb

pytestmark = pytest.mark.timeout(60)


def run_verb(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="liquidlab launch", exit_on_error=False)
    verb.add_arguments(parser)
    return verb.main(parser.parse_args(argv))


def test_module_follows_the_verb_contract() -> None:
    assert verb.NAME == "launch"
    assert isinstance(verb.HELP, str) and "\n" not in verb.HELP


def test_show_args_lists_defaults_and_choices(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_verb("lab", "--show-args") == 0
    out = capsys.readouterr().out
    assert "input" in out and "choices: auto, mouse, tracker, replay, script, none" in out
    assert "default: 'launch/scenes/lab.toml'" in out
    assert run_verb("--show-args", "--json", "lab") == 0
    rows = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    assert rows["render"]["choices"] == ["auto", "window", "headless", "none"]
    assert rows["input"]["default"] == "auto"


def test_print_shows_the_resolved_plan_without_running(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("LIQUIDLAB_LOG_DIR", str(tmp_path / "logs"))
    assert run_verb("--print", "--json", "--graph", "g1", "lab", "input:=mouse", "render:=none") == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["graph"] == "g1" and plan["args"]["input"] == "mouse"
    assert [e["name"] for e in plan["entries"]] == ["hub", "liquid", "colour", "mouse"]
    assert plan["entries"][1]["params"]["lockstep"] == "false"
    assert plan["entries"][3]["cmd"][:7] == [
        sys.executable,
        "-m",
        "liquidlab.tools.cli",
        "run",
        "mouse",
        "--name",
        "mouse",
    ]
    assert run_verb("-p", "demo") == 0
    text = capsys.readouterr().out
    assert "liquid [required]: " in text and "run script --name script" in text
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["labb"], "labb.toml: file: no such launch description"),
        (["lab", "input:=bogus"], "lab.toml: arg.input: 'bogus' is not one of auto, mouse"),
        (["lab", "colour:=red"], "lab.toml: arg.colour: set on the command line but not declared"),
        (["lab", "input=mouse"], "lab.toml: arguments: expected ARG:=VALUE, got 'input=mouse'"),
        (["--graph", "no good", "lab"], "bad graph name 'no good'"),
    ],
)
def test_bad_input_exits_2_with_file_field_and_reason(
    capsys: pytest.CaptureFixture[str], argv: list[str], expected: str
) -> None:
    assert run_verb(*argv) == 2
    assert expected in capsys.readouterr().err


@pytest.mark.parametrize(
    "scene, expected",
    [
        ("[world]\nrate_hz = 120.0\nspeed = 1\n", "bad-scene.toml: world.speed: "),
        (None, "bad-scene.toml: <file>: cannot read"),
    ],
)
def test_a_bad_scene_stops_the_launch_before_it_starts(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    scene: str | None,
    expected: str,
) -> None:
    monkeypatch.setenv("LIQUIDLAB_LOG_DIR", str(tmp_path / "logs"))
    path = tmp_path / "bad-scene.toml"
    if scene is not None:
        path.write_text(scene)
    assert run_verb("lab", f"scene:={path}", "render:=none") == 2
    assert expected in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()


def test_negative_timeout_is_a_usage_error() -> None:
    with pytest.raises(argparse.ArgumentError, match="expected seconds >= 0"):
        run_verb("lab", "--sigterm-timeout", "-1")


def test_bad_description_starts_nothing(launch, tmp_path: Path) -> None:
    marker = tmp_path / "started"
    run = launch(f"""
[[process]]
name = "first"
cmd = ["touch", "{marker}"]
[[process]]
name = "second"
cmd = ["true"]
respawn = "often"
""")
    code, out = run.finish()
    err = run.proc.stderr.read() if run.proc.stderr else ""
    assert code == 2
    assert "launch0.toml: process[1].respawn: must be true, false or 'on-failure'" in err
    assert out == ""
    assert not marker.exists() and not (tmp_path / "logs").exists()


TALK = """
[[node]]
kind = "talker"
params = { rate = 20 }
[[node]]
kind = "listener"
"""


def test_real_hub_and_nodes_run_and_stop(launch) -> None:
    run = launch(TALK, cli=True)
    run.expect(r"hub: started")
    run.expect(r"^\[listener\] .*heard Pose", timeout=20.0)
    assert hub_running(run.graph)
    run.signal(signal.SIGINT)
    code, out = run.finish(timeout=20.0)
    assert code == 0
    exits = [line.split()[1].rstrip(":") for line in out.splitlines() if "exited with" in line]
    assert exits == ["listener", "talker", "hub"]
    assert not hub_running(run.graph)


def test_a_running_hub_is_used(launch, tmp_path: Path) -> None:
    hub = launch('[[process]]\nname = "own"\ncmd = ["$(python)", "-m", "liquidlab.tools.cli", "run", "hub"]\n')
    deadline = time.monotonic() + 10.0
    while not hub_running(hub.graph) and time.monotonic() < deadline:
        time.sleep(0.05)
    run = launch(TALK)
    run.expect(r"a hub already runs in graph")
    run.expect(r"^\[listener\] .*heard Pose", timeout=20.0)
    run.signal(signal.SIGINT)
    code, out = run.finish(timeout=20.0)
    assert code == 0 and "hub: started" not in out
    hub.signal(signal.SIGINT)
    assert hub.finish(timeout=20.0)[0] == 0
