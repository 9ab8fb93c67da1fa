"""The node process's malloc setting: a large numpy temporary made again and again reuses its
pages instead of faulting them in anew each time (counted by the kernel, not timed)."""

import subprocess
import sys

import pytest

CHILD = """
import resource, sys
import numpy as np
from liquidlab.nodes.runtime.memory import keep_freed_memory
applied = keep_freed_memory() if sys.argv[1] == "kept" else None
a = np.ones(200_000)  # 1.6 MB: over glibc's first mmap threshold (128 KB)


def tick():  # as a model's tick: several large temporaries alive at once, then all freed
    parts = [a * k for k in range(1, 6)]
    return sum(p.sum() for p in parts)


for _ in range(3):
    tick()
start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(100):
    tick()
print(applied, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start)
"""


def faults(mode: str) -> tuple[str, int]:
    run = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, timeout=60, check=True)
    applied, count = run.stdout.split()
    return applied, int(count)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_kept_memory_serves_large_temporaries_without_page_faults():
    applied, kept = faults("kept")
    assert applied == "True"
    _, plain = faults("plain")
    assert plain > 20_000  # the freed 8 MB handed back and faulted in again: ~2,000 pages a tick
    assert kept < 2_000
