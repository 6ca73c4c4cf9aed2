"""sim.allocator: freed signal-length blocks stay in the process for reuse (glibc)."""

from __future__ import annotations

import ctypes.util
import platform
import subprocess
import sys
from pathlib import Path

import pytest

# A child process (the setting is process-wide): RSS after a 200 MB array is freed,
# with and without keep_freed_memory().
_CHILD = """
import sys
import numpy as np
from sim.allocator import keep_freed_memory

def rss_mb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024

if sys.argv[1] == "keep":
    assert keep_freed_memory() is True and keep_freed_memory() is True
before = rss_mb()
a = np.ones(25_000_000)          # 200 MB, touched
del a
print(rss_mb() - before)
"""


@pytest.mark.skipif(platform.system() != "Linux" or not ctypes.util.find_library("c")
                    or platform.libc_ver()[0] != "glibc", reason="glibc's mallopt only")
def test_keep_freed_memory_keeps_a_freed_block():
    def grown(mode):
        out = subprocess.run([sys.executable, "-c", _CHILD, mode], capture_output=True,
                             text=True, check=True, cwd=Path(__file__).resolve().parents[1])
        return float(out.stdout.strip())

    # default glibc: the block was mmapped and is unmapped at free (measured ~0 MB);
    # kept: it stays in the heap for the next array (measured ~191 MB)
    assert grown("default") < 20
    assert grown("keep") > 150
