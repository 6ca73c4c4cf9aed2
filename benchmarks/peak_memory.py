"""Peak memory of a command and all its child processes (e.g. the study's workers).

    python benchmarks/peak_memory.py [--interval 0.2] -- python -m sim.run \\
        scenarios/two_speaker.yaml --out /tmp/study --cache /tmp/cache

``/usr/bin/time -v`` reports the largest single process only; a study is a main
process and forked workers that share pages copy-on-write. This samples the process
tree every ``--interval`` seconds from ``/proc`` (Linux) and prints the peak of the
summed PSS (proportional set size: each shared page counted once in total, the honest
sum) and of the summed RSS (shared pages counted in every process: an upper bound),
plus the largest single RSS. Sampling can miss a spike shorter than the interval.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _tree(pid: int) -> list[int]:
    todo, seen = [pid], []
    while todo:
        p = todo.pop()
        seen.append(p)
        todo += _children(p)
    return seen


def _kib(pid: int, field: str, name: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/{name}").read_text().splitlines():
            if line.startswith(field):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interval", type=float, default=0.2, help="seconds between samples")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- command ...")
    args = ap.parse_args(argv)
    cmd = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not cmd:
        ap.error("give the command to measure after --")
    if not Path("/proc/self/smaps_rollup").exists():
        ap.error("needs Linux /proc/<pid>/smaps_rollup")
    proc = subprocess.Popen(cmd)
    peak = {"pss": 0, "rss": 0, "single": 0, "n": 0}
    t0 = time.perf_counter()
    while proc.poll() is None:
        pids = _tree(proc.pid)
        pss = sum(_kib(p, "Pss:", "smaps_rollup") for p in pids)
        rss = [_kib(p, "VmRSS:", "status") for p in pids]
        peak["pss"] = max(peak["pss"], pss)
        peak["rss"] = max(peak["rss"], sum(rss))
        peak["single"] = max(peak["single"], max(rss, default=0))
        peak["n"] = max(peak["n"], len(pids))
        time.sleep(args.interval)
    print(f"peak memory of the process tree (up to {peak['n']} processes, sampled every "
          f"{args.interval:g} s over {time.perf_counter() - t0:.0f} s): summed PSS "
          f"{peak['pss'] / 1024 ** 2:.2f} GiB, summed RSS {peak['rss'] / 1024 ** 2:.2f} GiB, "
          f"largest single RSS {peak['single'] / 1024 ** 2:.2f} GiB; exit status "
          f"{proc.returncode}", file=sys.stderr)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
