#!/usr/bin/env python3
"""Interleaved wall time and per-thread CPU of two (or more) binaries.

    python3 scripts/thread_cpu.py N BIN_A BIN_B ... -- ARGS...

Runs `BIN ARGS` N times for each binary, the binaries taking turns (so a
change in the host's speed hits all of them alike), and samples every
thread's CPU time from /proc/PID/task/*/schedstat every 5 ms until the
process exits. Prints, per binary, the median and range of the wall time
and the medians of its busiest and second-busiest thread's CPU (for
`rotordaq simulate`: the solver thread and the recording thread). Linux
only; stdout and stderr of the runs are discarded.
"""
import os
import statistics
import subprocess
import sys
import time


def run_once(cmd):
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = {}
    while p.poll() is None:
        try:
            for tid in os.listdir(f"/proc/{p.pid}/task"):
                try:
                    with open(f"/proc/{p.pid}/task/{tid}/schedstat") as f:
                        last[tid] = int(f.read().split()[0]) * 1e-9
                except OSError:
                    pass
        except OSError:
            pass
        time.sleep(0.005)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit status {p.returncode}")
    cpus = sorted(last.values(), reverse=True) + [0.0, 0.0]
    return wall, cpus[0], cpus[1]


def main(argv):
    if len(argv) < 4 or "--" not in argv:
        sys.exit(__doc__.strip())
    n = int(argv[1])
    i = argv.index("--")
    bins, args = argv[2:i], argv[i + 1 :]
    res = {b: [] for b in bins}
    for _ in range(n):
        for b in bins:
            res[b].append(run_once([b] + args))
    for b in bins:
        wall = [r[0] for r in res[b]]
        print(
            f"{b}: wall median {statistics.median(wall):.3f} s "
            f"(range {min(wall):.3f}-{max(wall):.3f}, {n} runs); "
            f"busiest thread {statistics.median(r[1] for r in res[b]):.3f} s CPU, "
            f"second {statistics.median(r[2] for r in res[b]):.3f} s"
        )


if __name__ == "__main__":
    main(sys.argv)
