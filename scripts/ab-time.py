#!/usr/bin/env python3
"""Times commands alternately, round after round, and prints the median wall time of each and of
the "simulated in X s wall" that `rig sim` prints: on a shared, noisy machine builds compared
side by side must see the same hours (hyperfine runs one command's rounds, then the next's).

    scripts/ab-time.py 10 "before=/tmp/old/rig sim --out /tmp/a" "after=target/release/rig sim --out /tmp/b"
"""
import re, statistics, subprocess, sys, time

rounds = int(sys.argv[1])
cmds = dict(a.split("=", 1) for a in sys.argv[2:])
wall = {k: [] for k in cmds}
printed = {k: [] for k in cmds}
for _ in range(rounds):
    for name, cmd in cmds.items():
        t0 = time.perf_counter()
        p = subprocess.run(cmd, shell=True, capture_output=True, text=True)
        wall[name].append(time.perf_counter() - t0)
        if p.returncode != 0:
            sys.exit(f"{name}: exit {p.returncode}\n{p.stderr}")
        m = re.search(r"simulated in ([0-9.]+) s wall", p.stdout)
        if m:
            printed[name].append(float(m.group(1)))
for name in cmds:
    line = f"{name}: whole command median {statistics.median(wall[name]):.3f} s (min {min(wall[name]):.3f})"
    if printed[name]:
        line += f"; printed median {statistics.median(printed[name]):.3f} s, all {sorted(printed[name])}"
    print(line)
