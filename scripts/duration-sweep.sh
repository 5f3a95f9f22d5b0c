#!/usr/bin/env bash
# The running-stability verdict against run length (docs/stability.md, "Verdict and run length"):
# the five default laws on {low, high} track x {200, 300} km/h x durations 20-120 s, track seed 1,
# one `rig sim` per case, and a table of each law's EN 14363 figures (track-shift force,
# bogie-frame acceleration: the largest 100 m sliding r.m.s.), railrig's flange-contact share
# and the verdict, per duration.
#
#   scripts/duration-sweep.sh [OUT]      (default: duration-sweep-out)
#
# DURATIONS="20 30 40 60 90 120" and SPEEDS="200 300" choose the cases.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${1:-duration-sweep-out}
read -r -a durations <<< "${DURATIONS:-20 30 40 60 90 120}"
read -r -a speeds <<< "${SPEEDS:-200 300}"
mkdir -p "$out"
cargo build --release -q -p rig || exit 1
for speed in "${speeds[@]}"; do
  for track in low high; do
    for d in "${durations[@]}"; do
      run="${track}_${speed}_${d}s"
      ./target/release/rig sim --duration "$d" --track "$track" --speed "$speed" --out "$out/$run" > "$out/$run.log" 2>&1
      echo "$run: exit $?"
    done
  done
done
python3 - "$out" "${durations[*]}" "${speeds[*]}" <<'PY'
import json, os, sys
out, durations, speeds = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
limits = None
print("\nEach cell: track-shift force kN / bogie-frame acceleration m/s^2 / share of the worst 100 m on the flange;")
print("**UNSTABLE**: an EN 14363 limit exceeded; (w): railrig's flange-contact warning (share >= 0.5).\n")
print("| track | km/h | law | " + " | ".join(f"{d} s" for d in durations) + " |")
print("|---|---|---|" + "---|" * len(durations))
rows = {}
for speed in speeds:
    for track in ("low", "high"):
        for d in durations:
            path = os.path.join(out, f"{track}_{speed}_{d}s", "report.json")
            if not os.path.exists(path):
                continue
            for run in json.load(open(path))["runs"]:
                v = run.get("verdict")
                if not v:
                    continue
                c = {k["name"]: k for k in v["criteria"]}
                ys, fr, fl = c["track_shift_force"], c["bogie_frame_acceleration"], c["sustained_flange_contact"]
                limits = (ys["limit"], fr["limit"], fl["limit"])
                cell = f"{ys['figure']:.1f} / {fr['figure']:.2f} / {fl['figure']:.2f}"
                if v["running_stability"] != "stable":
                    cell += f" **{v['running_stability'].upper()}**"
                if v["warnings"]:
                    cell += " (w)"
                rows.setdefault((track, speed, run["label"]), {})[d] = cell
for (track, speed, law), cells in rows.items():
    print(f"| {track} | {speed} | {law} | " + " | ".join(cells.get(d, "-") for d in durations) + " |")
if limits:
    print(f"\nLimits: {limits[0]:.1f} kN, {limits[1]:.2f} m/s^2 (EN 14363); flange warning at {limits[2]:.2f}.")
PY
