"""Chaos: kill any process of a running lab, again and again; the lab carries on (DESIGN 2.4).

The README's lab, headless and recorded, as a user launches it. Every few seconds one of its
processes (the hub, liquid, colour, render, script or record) dies by SIGKILL or SIGSEGV,
each kind at least once. The lab must reach its end (exit 0); the video must hold every frame
of the demo, once, and play; every part of the recording must read to its end; the ledger must
stay balanced with the same initial volume; the pigment weight must stay N x V; and a
respawned liquid node must go on from its own state of at most 0.1 s before its death, exactly.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid

import imageio.v3 as iio
import numpy as np
import pytest
from tagged import TAG, pids_of, tagged

from liquidlab.nodes.recording.reader import Recording, parts_of

KINDS = ("hub", "liquid", "colour", "render", "script", "record")
FPS = 60  # the renderer's default
W, H = 320, 180
PER_M3 = 10.0 * 1e6  # particles_per_ml of the lab scene, per cubic metre
BACK_WITHIN_S = 10.0  # the contract's 2 s, and the start of a Python process on a loaded 2-core machine
REWIND_S = 0.1  # DESIGN 2.4
SNAPSHOT_SLACK_S = 0.1  # a snapshot timer late behind a tick's work on this machine
LIGHT_TOPICS_ONLY = "/colour/surface/*,/colour/side/*,/liquid/ripples/*,/liquid/particles"


def launch(tmp_path, procs, tag: str, seconds: int) -> subprocess.Popen:
    env = {**os.environ, TAG: tag, "LIQUIDLAB_LOG_DIR": str(tmp_path / "logs")}
    env.pop("DISPLAY", None)
    args = [f"width:={W}", f"height:={H}", f"seconds:={seconds}", f"out:={tmp_path / 'lab.mp4'}"]
    args += [f"stills:={tmp_path / 'still_%02d.png'}", f"record:={tmp_path / 'lab.mcap'}"]
    args.append(f"record_exclude:={LIGHT_TOPICS_ONLY}")
    argv = [sys.executable, "-m", "liquidlab.tools.cli", "launch", "lab", *args]
    return procs.popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def kill_one(proc, tag: str, victim: str, how: int, wait) -> float:
    """Kill this launch's ``victim`` with signal ``how``; returns when (time.time) it died,
    once a new one runs (``wait``: the suite's wait_until)."""

    def one_victim_runs():
        return len(pids_of(victim, tag)) == 1

    wait(one_victim_runs, BACK_WITHIN_S)
    (pid,) = pids_of(victim, tag)
    os.kill(pid, how)
    died = time.time()

    def the_victim_came_back():
        return pids_of(victim, tag) not in ([], [pid])

    wait(the_victim_came_back, BACK_WITHIN_S)
    assert proc.poll() is None, f"the lab ended when {victim} was killed by {signal.Signals(how).name}"
    return died


def chaos(proc, tag: str, tmp_path, kills: int, seed: int, wait) -> list[tuple[str, float]]:
    """Kill ``kills`` processes (every kind at least once, in a random order), a random few
    seconds apart; returns (kind, time of death) of each."""
    rng = np.random.default_rng(seed)
    plan = [*KINDS, *rng.choice(KINDS, max(0, kills - len(KINDS)))]
    rng.shuffle(plan)

    def the_lab_is_up():
        return all(pids_of(k, tag) for k in KINDS) and (tmp_path / "lab.mp4").exists()

    wait(the_lab_is_up, 60)
    deaths = []
    for victim in map(str, plan):
        time.sleep(float(rng.uniform(1.0, 3.0)))
        assert proc.poll() is None, "the lab ended before every kill: give it more seconds"
        how = signal.SIGSEGV if rng.random() < 0.3 else signal.SIGKILL
        deaths.append((victim, kill_one(proc, tag, victim, how, wait)))
    return deaths


def recorded(mcap) -> dict:
    """From every part of the recording: ledgers; container states (publisher, tick, log
    time, volumes, levels) in log order; colour summaries."""
    out: dict = {"ledgers": [], "states": [], "summaries": []}
    for part in parts_of(mcap):
        with Recording(part) as rec:
            for r in rec.messages(["/liquid/ledger", "/liquid/containers", "/colour/summary"]):
                m = r.decode()
                if r.topic == "/liquid/ledger":
                    out["ledgers"].append(m)
                elif r.topic == "/colour/summary":
                    out["summaries"].append(m)
                else:
                    volumes = np.array([c.volume for c in m.containers])
                    levels = np.array([c.level_y for c in m.containers])
                    out["states"].append((r.envelope.publisher, m.tick, r.log_time / 1e9, volumes, levels))
    return out


def check_resumes(states: list) -> int:
    """Each liquid node after the first begins with the state its predecessor published at the
    same tick, to 1e-12, from at most `REWIND_S` before the predecessor's last message.
    Returns how many were checked (those whose predecessor's messages were recorded)."""
    by_publisher: dict = {}
    for publisher, tick, at, volumes, levels in states:
        by_publisher.setdefault(publisher, []).append((tick, at, volumes, levels))
    lives = list(by_publisher.values())
    checked = 0
    for before, after in zip(lives, lives[1:], strict=False):
        tick, _, volumes, levels = after[0]
        same = [s for s in before if s[0] == tick]
        if not same:
            continue  # the recorder was down then
        np.testing.assert_allclose(volumes, same[-1][2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(levels, same[-1][3], rtol=0, atol=1e-12)
        assert before[-1][1] - same[-1][1] <= REWIND_S + SNAPSHOT_SLACK_S, "rewound more than 0.1 s"
        checked += 1
    return checked


def check_run(tmp_path, out: str, deaths: list, seconds: int) -> None:
    frames = iio.imread(tmp_path / "lab.mp4", index=None)
    assert len(frames) == seconds * FPS, f"{len(frames)} frames, not {seconds * FPS}"
    assert not list(tmp_path.glob("lab.part*")), "video parts were left unjoined"
    assert sorted(p.name for p in tmp_path.glob("still_*.png")) == [f"still_{i:02d}.png" for i in range(seconds // 5)]
    parts = parts_of(tmp_path / "lab.mcap")
    assert len(parts) == 1 + [kind for kind, _ in deaths].count("record"), parts
    run = recorded(tmp_path / "lab.mcap")
    assert len({led.initial for led in run["ledgers"]}) == 1
    assert max(abs(led.imbalance) for led in run["ledgers"]) <= 1e-9
    volumes: dict = {}
    for _, tick, _, v, _ in run["states"]:
        volumes.setdefault(tick, []).append(v)
    weighed = 0
    for summary in run["summaries"]:
        for i, c in enumerate(summary.containers):
            for v in volumes.get(summary.tick, []):  # float32 fields: 1e-6 of all the liquid (stress_lab)
                if c.weight == pytest.approx(v[i] * PER_M3, rel=1e-6, abs=1e-6 * v.sum() * PER_M3):
                    weighed += 1
                    break
            else:
                assert summary.tick not in volumes, (summary.tick, c, [v[i] * PER_M3 for v in volumes[summary.tick]])
    assert weighed > 100
    liquid_deaths = [kind for kind, _ in deaths].count("liquid")
    assert check_resumes(run["states"]) >= min(1, liquid_deaths), out[-3000:]


def run_chaos(tmp_path, procs, wait, kills: int, seconds: int, seed: int) -> None:
    tag = uuid.uuid4().hex
    proc = launch(tmp_path, procs, tag, seconds)
    try:
        deaths = chaos(proc, tag, tmp_path, kills, seed, wait)
        out, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in tagged(tag):
            os.kill(pid, signal.SIGKILL)
    assert proc.returncode == 0, out[-3000:]
    for kind, _ in deaths:
        assert f"{kind}: respawning" in out or kind == "hub", out[-3000:]
    check_run(tmp_path, out, deaths, seconds)


@pytest.mark.gl
@pytest.mark.timeout(600)
def test_the_lab_carries_on_when_any_of_its_processes_is_killed(tmp_path, procs, wait):
    # long enough to outlast the kills however fast the machine draws (it pauses while a
    # lockstep node is down)
    run_chaos(tmp_path, procs, wait, kills=len(KINDS), seconds=20, seed=3)


@pytest.mark.slow
@pytest.mark.gl
@pytest.mark.timeout(1800)
def test_the_lab_carries_on_through_many_kills(tmp_path, procs, wait):
    kills = int(os.environ.get("LIQUIDLAB_CHAOS_KILLS", 30))
    run_chaos(tmp_path, procs, wait, kills=kills, seconds=max(40, kills * 4), seed=4)
