"""The lab benchmark's measuring code, on real processes: the /proc CPU sampler, the lab runner."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from liquidlab.tools.bench import lab

BUSY = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end: pass\n"
# a command name (comm) with a space and a ')' in it, which breaks a naive split of /proc/PID/stat
RENAME = "import ctypes\nctypes.CDLL(None).prctl(15, b'x) (y z', 0, 0, 0)\n"


def _child(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code])


@pytest.fixture
def children():
    started: list[subprocess.Popen] = []
    yield lambda code: started.append(_child(code)) or started[-1]
    for p in started:
        p.kill()
        p.wait(5)


def test_sampler_tells_a_spinning_process_from_a_sleeping_one(children):
    spinner = children(RENAME + BUSY.format(s=3))
    sleeper = children("import time; time.sleep(3)")
    time.sleep(0.3)  # past interpreter start-up
    sampler = lab.CpuSampler({"spin": spinner.pid, "sleep": sleeper.pid})
    time.sleep(1.0)
    s = sampler.take()
    assert s["cpu_pct"]["spin"] > 20  # a core's worth, shared with whatever else runs here
    assert s["cpu_pct"]["sleep"] < 5
    assert 0 <= s["machine_cores"] <= os.cpu_count() + 0.1
    with open(f"/proc/{spinner.pid}/comm") as f:
        assert f.read().strip() == "x) (y z"  # the parse above really met the awkward name


def test_cpu_seconds_grows_with_work(children):
    spinner = children(BUSY.format(s=2))
    time.sleep(0.3)
    first = lab.cpu_seconds(spinner.pid)
    time.sleep(0.5)
    assert lab.cpu_seconds(spinner.pid) > first


def test_summarise_gives_medians_and_totals():
    samples = [
        {
            "cpu_pct": {"liquid": c},
            "machine_cores": 1.0,
            "tick_ms_p50": {"liquid": 0.5},
            "tick_ms_p99": {},
            "stats_fps": None,
            "frame_fps": 60.0,
            "substeps": k,
            "side_buffers": 2,
            "view_published": 1,
            "heavy_published": {t: 3 for t in lab.HEAVY},
        }
        for c, k in ((10.0, 4), (30.0, 6), (20.0, 0))
    ]
    s = lab.summarise(samples)
    assert s["cpu_pct"]["liquid"] == {"median": 20.0, "min": 10.0, "max": 30.0}
    assert s["total_cores"]["median"] == pytest.approx(0.2)
    assert s["other_cores"]["median"] == pytest.approx(0.8)
    assert s["substeps_total"] == 10
    assert s["fps"] is None and s["tick_ms_p50"]["colour"] is None
    assert s["heavy_published"]["/colour/side/"] == 9


def test_lab_without_renderer_comes_up_is_sampled_and_leaves_nothing_running():
    with lab.Lab("launch/scenes/idle.toml", "none", "none") as running:
        pids = running.pids()
        probe = lab.Probe(running)
        try:
            samples = lab.sample(running, probe, 1, 0.5)
        finally:
            probe.close()
    assert set(pids) == {"hub", "liquid", "colour"}
    assert samples[0]["tick_ms_p50"]["liquid"] > 0
    assert set(samples[0]["heavy_published"]) == set(lab.HEAVY)
    for pid in pids.values():
        assert not os.path.exists(f"/proc/{pid}") or "Z" in open(f"/proc/{pid}/stat").read().split()[2]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_quick_run_produces_every_figure(tmp_path):
    r = lab.run(tmp_path, quick=True)
    assert (tmp_path / "lab.json").exists()
    for case in ("busy", "idle", "opaque", "no_render", "latency"):
        assert r[case]["cpu_pct"]["liquid"]["median"] >= 0
    assert r["busy"]["fps"]["median"] > 0
    assert r["latency"]["latency"]["shown"] > 0
    assert set(r["findings"]["side_buffers"]) == {"busy", "opaque", "no_render"}
    assert "| render fps" in lab.table(r)


def test_misses_say_each_target_the_busy_lab_missed_with_its_figure():
    from liquidlab.tools.bench import lab as lab_bench

    findings = {
        "fps": 59.0,
        "liquid_tick_ms_p50": 1.1,
        "colour_tick_ms_p50": 1.5,
        "latency_frames_p50": None,
        "total_cores": 1.2,
        "idle_nodes_over_2pct": ["render"],
    }
    held = lab_bench.misses({"findings": findings | {"fps": 59.9}})  # its 60 fps cap, a slice's jitter off
    assert not any(m.startswith("render fps") for m in held)
    assert lab_bench.misses({"findings": findings}) == [
        "render fps 59 < 59.4",
        "liquid tick p50 (ms) 1.1 > 1",
        "pose → frame p50 (frame periods) none measured > 2",
        "idle scene: render above 2 % CPU",
    ]
