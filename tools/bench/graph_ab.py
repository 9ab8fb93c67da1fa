"""`liquidlab bench graph --against REV`: the node API's 1 KB latency, this tree against a git
revision, paired message by message in one run.

Why: a change on the message path moves a node's latency by a few µs, while this VM's hop moves
by tens between repeats of `bench graph` (README): two versions run one after the other differ
by the moment more than by their code. Here both stacks run at once, each sending its 1 KB
messages in its own third of the 2 ms period and a raw proxy (what the hop costs that moment)
in the last, the layout `bench graph`'s interleaved run had before its hub case. Each round is fresh processes for
the three arms, and the rounds go through every order of the arms in the period: each arm
sends after a node API's message as often as after the proxy's. (With one order turned round,
the arm that followed the other node arm read 9-12 µs slower when both ran the same code.)

The revision's arm runs its own code: the package folders of `git archive REV`, unpacked as a
`liquidlab` package in a temporary folder that goes first on that arm's PYTHONPATH, driven by
ab_arm.py through the revision's own bench (its hub, receiver and sender). `--against HEAD` on
a clean tree pairs the code with itself: what the harness reads when nothing changed.
"""

from __future__ import annotations

import io
import itertools
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from . import ab_arm
from .graph import INTERVAL_S, N_LATENCY, _stats

ORDERS = tuple(itertools.permutations(range(3)))  # arm k sends in third ORDERS[round][k]
ROUNDS = 4 * len(ORDERS)  # 24, about 90 s: one round reads ±15-40 µs of A/A (README)
REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("messages", "nodes", "launch", "tools")  # the folders installed as liquidlab.* (pyproject.toml)
ARMS = ("this", "rev", "proxy")  # this tree's node API, the revision's, and a raw proxy (this tree's)
START_AFTER_S = 1.5  # the senders wait 0.5 s (raw) and 0.8 s (node API) once their receiver is up
SKIP = 10  # the first messages of a round include connection set-up (as `bench graph`)


class AgainstError(Exception):
    """A revision that cannot be run: not a commit, no git checkout, or a bench too old."""


def checkout(rev: str, into: Path) -> str:
    """Unpack `rev`'s package folders as `into/liquidlab`; returns the commit's short hash."""
    if not (REPO / ".git").exists():
        raise AgainstError("this liquidlab is not a git checkout: --against needs one")
    found = _git("rev-parse", "--verify", "--quiet", "--short", f"{rev}^{{commit}}")
    if found.returncode != 0:
        raise AgainstError(f"{rev!r} is not a commit of this checkout")
    commit = found.stdout.decode().strip()
    archive = _git("archive", "--format=tar", "--prefix=liquidlab/", commit, *PACKAGES)
    if archive.returncode != 0:
        raise AgainstError(
            f"{rev!r} ({commit}) has not the package folders {', '.join(PACKAGES)}: {archive.stderr.decode().strip()}"
        )
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        if hasattr(tarfile, "data_filter"):  # Python 3.11.4 on
            tar.extractall(into, filter="data")
        else:
            tar.extractall(into)  # noqa: S202 (git's own archive of this repository)
    return commit


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, timeout=60)


class Arm:
    """One arm's driver process (ab_arm.py): `case` of the liquidlab at `tree` (None: this one)."""

    def __init__(self, name: str, case: str, tree: Path | None, n: int, offset_ns: int):
        env = dict(os.environ)
        if tree is not None:
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(tree), env.get("PYTHONPATH")]))
        self.name = name
        self.process = subprocess.Popen(
            [sys.executable, ab_arm.__file__, case, str(n), str(offset_ns)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )

    def line(self) -> str:
        """Its next line on stdout; AgainstError with its stderr if it ended instead."""
        text = self.process.stdout.readline()
        if not text:
            self.process.wait(10)
            why = self.process.stderr.read().strip().splitlines()
            if self.process.returncode == ab_arm.TOO_OLD:
                raise AgainstError(f"the revision {why[-1] if why else 'cannot be run'}")
            raise RuntimeError(
                f"the {self.name} arm exited with {self.process.returncode}: {why[-1] if why else 'no message'}"
            )
        return text.strip()

    def close(self) -> None:
        """End the driver if it has not ended: SIGTERM, which has it end its case's processes
        (each given 5 s to go) before it goes."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.process.wait(10)
        for stream in (self.process.stdin, self.process.stdout, self.process.stderr):
            stream.close()


def run_round(n: int, tree: Path, order: tuple[int, ...]) -> dict:
    """One round: the three arms at once, arm k in third order[k] of each period;
    {arm: its receiver's report}."""
    period_ns = round(INTERVAL_S * 1e9)
    cases = {"this": ("node", None), "rev": ("node", tree), "proxy": ("proxy", None)}
    arms = []
    try:
        for k, name in enumerate(ARMS):
            case, root = cases[name]
            arms.append(Arm(name, case, root, n, order[k] * period_ns // len(ARMS)))
        for arm in arms:
            if (said := arm.line()) != "ready":
                raise RuntimeError(f"the {arm.name} arm said {said!r}, not 'ready'")
        start_ns = time.monotonic_ns() + round(START_AFTER_S * 1e9)
        for arm in arms:
            arm.process.stdin.write(f"{start_ns}\n")
            arm.process.stdin.flush()
        return {arm.name: json.loads(arm.line()) for arm in arms}
    finally:
        for arm in arms:
            arm.close()


def run(out_dir: Path, rev: str, quick: bool = False) -> dict:
    """Rounds of `run_round`, summarised (`summarise`), written to graph-ab.json."""
    n = 150 if quick else N_LATENCY
    with tempfile.TemporaryDirectory(prefix="liquidlab-rev-") as tree:
        commit = checkout(rev, Path(tree))
        reports = [run_round(n, Path(tree), ORDERS[k % len(ORDERS)]) for k in range(2 if quick else ROUNDS)]
        for report in reports:  # a revision that ran this tree's code would make the A/B void
            if not Path(report["rev"]["bench_module"]).is_relative_to(Path(tree).resolve()):
                raise RuntimeError(f"the revision's arm ran {report['rev']['bench_module']}, not the revision")
    results = summarise([{name: r["lat_us"] for name, r in report.items()} for report in reports], n)
    results |= {
        "against": rev,
        "commit": commit,
        "rev_turns_on_time": all(report["rev"].get("turns_on_time", False) for report in reports),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "graph-ab.json").write_text(json.dumps(results, indent=2))
    return results


def summarise(rounds: list[dict[str, list[float]]], n: int) -> dict:
    """`rounds`: each round's latencies (µs) per arm. Per arm, the p50 of each round (after the
    first SKIP messages); this tree minus the revision and each node arm over the proxy, taken
    round by round (the arms of a round ran side by side), as median, min and max."""
    p50 = {name: [float(np.median(r[name][SKIP:])) for r in rounds] for name in ARMS}
    diff = [a - b for a, b in zip(p50["this"], p50["rev"])]
    return {
        "suite": "graph-ab",
        "rounds": len(rounds),
        "messages_per_round": n,
        "received": {name: [len(r[name]) for r in rounds] for name in ARMS},
        "p50_us_by_round": p50,
        "p50_us": {name: _stats(v) for name, v in p50.items()},
        "this_minus_rev_us": _stats(diff) | {"lower_in": sum(d < 0 for d in diff)},
        "over_proxy": {name: _stats([a / b for a, b in zip(p50[name], p50["proxy"])]) for name in ("this", "rev")},
    }


def table(r: dict) -> str:
    def f(s, digits=0):
        return f"{s['median']:.{digits}f} ({s['min']:.{digits}f} to {s['max']:.{digits}f})"

    label = {"this": "this tree", "rev": f"`{r['against']}` ({r['commit']})", "proxy": "raw proxy"}
    rows = [
        f"| arm | 1 KB p50 (µs), median (min to max) of {r['rounds']} rounds | ÷ raw proxy, paired |",
        "|---|---|---|",
    ]
    for name in ARMS:
        ratio = f"×{f(r['over_proxy'][name], 2)}" if name in r["over_proxy"] else ""
        rows.append(f"| {label[name]} | {f(r['p50_us'][name])} | {ratio} |")
    d = r["this_minus_rev_us"]
    rows += [
        "",
        f"this tree minus {label['rev']}: {d['median']:+.1f} µs ({d['min']:+.1f} to {d['max']:+.1f}), "
        f"lower in {d['lower_in']} of {r['rounds']} rounds",
    ]
    if r.get("rev_turns_on_time") is False:
        rows.append(
            f"(not like for like: {label['rev']}'s node sender, before `graph._turn_wait`, sends up to "
            "1 ms after its turn, into another arm's third, which this tree's does not)"
        )
    return "\n".join(rows)
