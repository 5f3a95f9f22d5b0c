#!/usr/bin/env python3
"""Compares two `rig sim` report.json files run by run: the r.m.s., maximum, Sperling index and
EN 12299 index of every motion, in % of the first file's figure, and the largest of each.

    scripts/compare-reports.py REFERENCE/report.json OTHER/report.json

Used to state an integrator's closed-loop accuracy (docs/plant.md), e.g. the default build
against `rig sim --integrator rk4:32`. Standard library only."""
import json
import sys


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    ref, other = (json.load(open(p)) for p in sys.argv[1:3])
    worst = {}
    for ra, rb in zip(ref["runs"], other["runs"], strict=True):
        if ra["controller"] != rb["controller"]:
            print(f"runs differ: {ra['controller']} against {rb['controller']}", file=sys.stderr)
            return 1
        for ma, mb in zip(ra["motions"], rb["motions"], strict=True):
            for k in ("rms", "max_abs", "sperling", "en12299"):
                a, b = ma.get(k), mb.get(k)
                if not isinstance(a, (int, float)) or not isinstance(b, (int, float)) or a == 0:
                    continue
                d = (b / a - 1.0) * 100.0
                print(f"{ra['controller']:<20} {ma['motion']:<8} {k:<9} {a:12.6g} {b:12.6g} {d:+8.3f} %")
                if abs(d) >= abs(worst.get(k, (0.0,))[0]):
                    worst[k] = (d, ra["controller"], ma["motion"])
    for k, (d, c, m) in worst.items():
        print(f"largest {k}: {d:+.3f} % ({c}, {m})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
