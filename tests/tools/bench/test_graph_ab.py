"""`bench graph --against REV`: a revision's own code in one arm, this tree's in another, paired
round by round; bad revisions refused with the reason."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from liquidlab.tools.bench import graph_ab

pytestmark = pytest.mark.skipif(not (graph_ab.REPO / ".git").exists(), reason="needs a git checkout")


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(graph_ab.REPO), *args], capture_output=True, text=True, check=True
    ).stdout.strip()


def _cli(*args: str, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "liquidlab.tools.cli", "bench", *args, "-o", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_differences_and_ratios_are_taken_round_by_round():
    # The hop moved (proxy 100, 300 µs a round); this tree 10 µs under the revision in the first
    # round and 30 over in the second: medians of the arms alone would hide both.
    skip = [0.0] * graph_ab.SKIP  # the first messages of a round are left out
    rounds = [
        {"this": skip + [110.0] * 5, "rev": skip + [120.0] * 5, "proxy": skip + [100.0] * 5},
        {"this": skip + [390.0] * 5, "rev": skip + [360.0] * 5, "proxy": skip + [300.0] * 5},
    ]
    r = graph_ab.summarise(rounds, 15) | {"against": "HEAD~1", "commit": "abc1234"}
    assert r["this_minus_rev_us"] == pytest.approx({"median": 10.0, "min": -10.0, "max": 30.0, "lower_in": 1})
    assert r["over_proxy"]["this"] == pytest.approx({"median": 1.2, "min": 1.1, "max": 1.3})
    assert r["over_proxy"]["rev"] == pytest.approx({"median": 1.2, "min": 1.2, "max": 1.2})
    assert r["received"]["this"] == [15, 15]
    text = graph_ab.table(r)
    assert "| `HEAD~1` (abc1234) | 240 (120 to 360) | ×1.20 (1.20 to 1.20) |" in text
    assert "this tree minus `HEAD~1` (abc1234): +10.0 µs (-10.0 to +30.0), lower in 1 of 2 rounds" in text
    assert "not like for like" not in text and "not like for like" not in graph_ab.table(
        r | {"rev_turns_on_time": True}
    )
    late = graph_ab.table(r | {"rev_turns_on_time": False})  # a revision from before `_turn_wait`
    assert "(not like for like: `HEAD~1` (abc1234)'s node sender, before `graph._turn_wait`, sends up to 1 ms" in late


def test_every_order_of_the_arms_in_the_period_comes_equally_often():
    orders = [graph_ab.ORDERS[k % len(graph_ab.ORDERS)] for k in range(graph_ab.ROUNDS)]
    for arm in range(len(graph_ab.ARMS)):
        for other in range(len(graph_ab.ARMS)):
            if other != arm:  # how often `arm` sends right after `other`
                after = sum((o[arm] - o[other]) % 3 == 1 for o in orders)
                assert after == graph_ab.ROUNDS // 2


def test_a_round_runs_the_revision_s_code_beside_this_tree_s(tmp_path):
    commit = graph_ab.checkout("HEAD", tmp_path)
    assert commit == _git("rev-parse", "--short", "HEAD")
    report = graph_ab.run_round(60, tmp_path, graph_ab.ORDERS[1])
    assert set(report) == set(graph_ab.ARMS)
    for arm in graph_ab.ARMS:
        assert report[arm]["count"] == 60 and min(report[arm]["lat_us"]) > 0
    assert graph_ab.Path(report["rev"]["bench_module"]).is_relative_to(tmp_path.resolve())
    assert graph_ab.Path(report["this"]["bench_module"]).is_relative_to(graph_ab.REPO)
    assert report["this"]["turns_on_time"] and report["rev"]["turns_on_time"] == (
        "def _turn_wait" in (tmp_path / "liquidlab" / "tools" / "bench" / "graph.py").read_text()
    )
    # the round leaves none of its processes running (a hub, or a sender in its hold)
    case = [pid for arm in graph_ab.ARMS for pid in report[arm]["pids"]]
    assert len(case) == 9  # each arm's hub or proxy, receiver and sender
    assert not [pid for pid in case if _alive(pid)]


def test_a_name_that_is_no_commit_exits_2_and_names_it(tmp_path):
    done = _cli("graph", "--against", "no-such-rev", tmp_path=tmp_path)
    assert done.returncode == 2
    assert "--against no-such-rev: 'no-such-rev' is not a commit of this checkout" in done.stderr
    assert not (tmp_path / "graph-ab.json").exists()


def test_against_pairs_the_graph_suite_only(tmp_path):
    done = _cli("liquid", "--against", "HEAD", tmp_path=tmp_path)
    assert done.returncode == 2 and "--against pairs the graph suite only, not liquid" in done.stderr


def test_a_revision_from_before_the_graph_bench_is_refused_with_the_reason(tmp_path):
    added = _git("log", "--diff-filter=A", "--format=%H", "--", "tools/bench/graph.py").splitlines()
    if (
        not added
        or subprocess.run(
            ["git", "-C", str(graph_ab.REPO), "rev-parse", "--verify", "--quiet", f"{added[-1]}^"], capture_output=True
        ).returncode
        != 0
    ):
        pytest.skip("this clone holds no commit from before tools/bench/graph.py")
    done = _cli("graph", "--against", f"{added[-1]}^", tmp_path=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "the revision has no tools/bench/graph.py to run" in done.stderr


def _children(pid: int) -> set[int]:
    """The processes whose parent is `pid` (from /proc)."""
    found = set()
    for stat in graph_ab.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.add(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = graph_ab.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not graph_ab.Path("/proc/self/stat").exists(), reason="reads /proc")
def test_an_arm_closed_before_its_round_leaves_no_process_behind():
    arm = graph_ab.Arm("this", "node", None, 60, 0)
    try:
        assert arm.line() == "ready"
        case = _children(arm.process.pid)
        assert len(case) >= 3  # its hub, receiver and sender (and multiprocessing's own helpers)
    finally:
        arm.close()
    assert arm.process.returncode != 0
    deadline = time.monotonic() + 10
    while any(map(_alive, case)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(map(_alive, case)), [p for p in case if _alive(p)]
