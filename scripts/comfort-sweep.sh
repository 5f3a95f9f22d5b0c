#!/usr/bin/env bash
# The semi-active study's sweep (docs/study.md, "Comfort-weighted designs"): every law of
# CONTROLLERS on 3 track seeds x {low, high} x {200, 300, 350} km/h, 60 s each, one `rig sim` per
# case, and a table of lateral r.m.s., Sperling, max and EN 12299 N (comfort index of the
# lateral motion) against passive and against continuous skyhook.
#
#   scripts/comfort-sweep.sh [GAIN_DIR] [OUT]      (defaults: gains/default, sweep-out)
#
# SEEDS="4 5 6" (default "1 2 3") sweeps other track seeds: a held-out check of a design chosen
# on the default ones.
#
# REPEATS=N (default 1) also runs each case under N-1 further sensor-noise realisations on the
# same track (`rig sim --noise-seed`, seeds 100, 102, ...: even, because the sensors' xorshift
# word is (seed + 1000) | 1, so seeds 2k and 2k+1 give the same noise) and adds the ensemble
# table: each law's difference to continuous skyhook, paired by realisation, as mean and 95 %
# interval (Student t), and whether it is ahead by the mean and clear of zero.
#
# A case whose run fails is listed with the first line of its error, not dropped; a case with
# unstable running (rig sim exit 3: above the vehicle's nonlinear critical speed, docs/plant.md)
# is in the table and named as such.
set -uo pipefail
cd "$(dirname "$0")/.."
gains_dir=${1:-gains/default}
out=${2:-sweep-out}
controllers=${CONTROLLERS:-passive,skyhook_continuous,hinf,nonfragile_hinf}
duration=${DURATION:-60}
repeats=${REPEATS:-1}
read -r -a seeds <<< "${SEEDS:-1 2 3}"
mkdir -p "$out"
cargo build --release -q -p rig || exit 1
for speed in 200 300 350; do
  for track in low high; do
    for seed in "${seeds[@]}"; do
      case="${track}_${speed}_s${seed}"
      for ((r = 0; r < repeats; r++)); do
        if ((r == 0)); then run=$case noise=(); else ns=$((98 + 2 * r)) run="$case@n$((98 + 2 * r))" noise=(--noise-seed "$ns"); fi
        ./target/release/rig sim --controllers "$controllers" --duration "$duration" --seed "$seed" "${noise[@]}" \
          --track "$track" --speed "$speed" --gains "$gains_dir" --out "$out/$run" > "$out/$run.log" 2>&1
        case $? in
          0) echo "$run: done" ;;
          3) echo "$run: done, unstable running ($(grep -m1 -o 'in the runs of [^(]*' "$out/$run.log"))" ;;
          *) echo "$run: FAILED: $(grep -m1 'error' "$out/$run.log")" ;;
        esac
      done
    done
  done
done
python3 - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
rows, failed = [], []
ensemble = {}
for case in sorted(os.listdir(out)):
    f = os.path.join(out, case, "report.json")
    if "@" in case:
        if os.path.isfile(f):
            ensemble.setdefault(case.split("@")[0], []).append(
                {r["controller"]: next(m for m in r["motions"] if m["motion"] == "lateral") for r in json.load(open(f))["runs"]})
        continue
    if not os.path.isfile(f):
        if os.path.isdir(os.path.join(out, case)) or case.endswith(".log"):
            name = case[:-4] if case.endswith(".log") else case
            if not os.path.isfile(os.path.join(out, name, "report.json")) and name not in failed:
                failed.append(name)
        continue
    runs = {r["controller"]: next(m for m in r["motions"] if m["motion"] == "lateral") for r in json.load(open(f))["runs"]}
    rows.append((case, runs))
keys = [("rms", "r.m.s."), ("sperling", "Sperling"), ("max_abs", "max"), ("en12299", "EN 12299 N")]
laws = [l for l in rows[0][1] if l != "passive"] if rows else []
print("| case | law | " + " | ".join(f"{n} vs passive" for _, n in keys) + " | r.m.s. vs skyhook | Sperling vs skyhook |")
print("|---|---|" + "---|" * (len(keys) + 2))
wins = {l: 0 for l in laws}
for case, runs in rows:
    p, s = runs["passive"], runs.get("skyhook_continuous")
    for l in laws:
        r = runs[l]
        ch = [f"{100 * (r[k] / p[k] - 1):+.2f} %" for k, _ in keys]
        vs = [f"{100 * (r[k] / s[k] - 1):+.2f} %" if s else "—" for k in ("rms", "sperling")]
        if s and l != "skyhook_continuous" and r["rms"] < s["rms"] and r["sperling"] < s["sperling"]:
            wins[l] += 1
        print(f"| {case} | {l} | " + " | ".join(ch + vs) + " |")
print()
for l in laws:
    if l != "skyhook_continuous":
        print(f"{l}: beats continuous skyhook on both lateral r.m.s. and Sperling in {wins[l]} of {len(rows)} cases that ran")
for f in failed:
    print(f"{f}: did not run ({open(os.path.join(out, f + '.log')).read().strip().splitlines()[-1][:160]})")
if not ensemble:
    sys.exit(0)
# Student t, two-sided 95 %, by degrees of freedom.
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
       11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 19: 2.093, 29: 2.045}
def interval(xs):
    n = len(xs)
    m = sum(xs) / n
    sd = (sum((x - m) ** 2 for x in xs) / (n - 1)) ** 0.5
    t = T95.get(n - 1) or next(v for k, v in sorted(T95.items(), reverse=True) if k <= n - 1)
    return m, t * sd / n ** 0.5
print()
n_real = 1 + max(len(v) for v in ensemble.values())
print(f"Ensemble over sensor-noise realisations (up to {n_real} per case, the track the same): "
      "difference to continuous skyhook, mean ± 95 % interval")
print()
print("| case | law | realisations | r.m.s. vs skyhook | Sperling vs skyhook | r.m.s. spread (min … max) | verdict |")
print("|---|---|---|---|---|---|---|")
by_mean = {l: 0 for l in laws if l != "skyhook_continuous"}
clear_win = dict(by_mean); clear_loss = dict(by_mean)
for case, runs in rows:
    members = [runs] + ensemble.get(case, [])
    for l in by_mean:
        d = [(100 * (m[l]["rms"] / m["skyhook_continuous"]["rms"] - 1), 100 * (m[l]["sperling"] / m["skyhook_continuous"]["sperling"] - 1))
             for m in members if l in m and "skyhook_continuous" in m]
        if len(d) < 2:
            continue
        (mr, hr), (ms, hs) = interval([x for x, _ in d]), interval([y for _, y in d])
        ahead = mr < 0 and ms < 0
        by_mean[l] += ahead
        if mr + hr < 0 and ms + hs < 0:
            verdict = "ahead, clear"; clear_win[l] += 1
        elif mr - hr > 0 or ms - hs > 0:
            verdict = "behind, clear"; clear_loss[l] += 1
        else:
            verdict = "ahead by the mean, not clear" if ahead else "behind by the mean, not clear"
        lo, hi = min(x for x, _ in d), max(x for x, _ in d)
        print(f"| {case} | {l} | {len(d)} | {mr:+.2f} ± {hr:.2f} % | {ms:+.2f} ± {hs:.2f} % | {lo:+.2f} … {hi:+.2f} % | {verdict} |")
print()
for l in by_mean:
    print(f"{l}: ahead of continuous skyhook on both by the ensemble mean in {by_mean[l]} of {len(rows)} cases "
          f"({clear_win[l]} clear of zero on both; behind, clear of zero on one, in {clear_loss[l]})")
PY
