"""Reads `rig monitor` screens captured by tmux (tests/vcan/cases/monitor-tmux.sh).

  live SCREEN              every message of the semi-active schedule live, E2E clean, values plausible
  paused A B               both say PAUSED and are identical
  resumed A B              B no longer paused, with more frames than A
  filtered SCREEN NAME...  exactly these messages are listed

The columns are found from the header line, so the check follows the layout, not byte offsets.
"""
import re
import sys

# The semi-active loop's messages: the emulator's and the daemon's.
SCHEDULE = ["SensorFront", "SensorRear", "DamperCommand", "DamperFeedback", "RigStatus", "RigTiming", "EmulatorStatus"]
# Physical plausibility of a running ride (well inside the DBC ranges, which are the sensors').
BOUNDS = {
    "body_accel_front_mps2": (-2.0, 2.0), "body_accel_rear_mps2": (-2.0, 2.0),
    "bogie_accel_front_mps2": (-15.0, 15.0), "bogie_accel_rear_mps2": (-15.0, 15.0),
    "lat_stroke_front_m": (-0.05, 0.05), "lat_stroke_rear_m": (-0.05, 0.05),
    "roll_stroke_front_m": (-0.05, 0.05), "body_roll_rate_radps": (-0.2, 0.2),
    "current_front_a": (0.0, 2.0), "current_rear_a": (0.0, 2.0),
    "measured_current_front_a": (0.0, 2.0), "measured_current_rear_a": (0.0, 2.0),
}
EXPECTED = {"rig_mode": "Active", "controller_kind": "NonfragileHInf", "emulator_state": "Running", "clock_mode": "Lockstep"}


def parse(path):
    lines = open(path, encoding="utf-8").read().splitlines()
    title = lines[0]
    hi = next(i for i, l in enumerate(lines) if l.startswith("ID ") and "Signals" in l)
    head = lines[hi]
    cols = ["ID", "Message", "Hz / DBC", "Frames", "E2E", "Gaps", "Errors", "Signals"]
    starts = [head.index(c) for c in cols]
    rows, cur = {}, None
    for l in lines[hi + 1:-1]:
        if not l.strip():
            continue
        fields = [l[a:b].strip() for a, b in zip(starts, starts[1:] + [len(l)])]
        if fields[0]:
            cur = dict(zip(cols, fields))
            cur["signals"] = fields[7]
            rows[cur["Message"]] = cur
        elif cur is not None:
            cur["signals"] += "  " + fields[7]
    return title, rows


def signals(text):
    """name value [unit] entries, separated by two spaces."""
    out = {}
    for entry in text.split("  "):
        parts = entry.strip().split(" ")
        if len(parts) >= 2 and re.fullmatch(r"[a-z0-9_]+", parts[0]):
            out[parts[0]] = parts[1]
    return out


def frames_of(title):
    return int(re.search(r"frames (\d+)", title).group(1))


def live(path):
    title, rows = parse(path)
    problems = []
    for name in SCHEDULE:
        r = rows.get(name)
        if r is None:
            problems.append(f"{name}: not on the screen")
            continue
        rate, nominal = r["Hz / DBC"].split("/")
        if rate in ("—", "0.0"):
            problems.append(f"{name}: not live (rate {rate})")
        if not (r["E2E"] == "ok" or r["E2E"].startswith("late") or r["E2E"].startswith("lost")):
            problems.append(f"{name}: E2E {r['E2E']}")
        values = {} if r["signals"].startswith("no frame decoded") else signals(r["signals"])
        if not values:
            problems.append(f"{name}: no signals ({r['signals']!r})")
        for s, v in values.items():
            if s in BOUNDS:
                lo, hi = BOUNDS[s]
                if not lo <= float(v) <= hi:
                    problems.append(f"{name}.{s} = {v} outside [{lo}, {hi}]")
            if s in EXPECTED and v != EXPECTED[s]:
                problems.append(f"{name}.{s} = {v}, expected {EXPECTED[s]}")
        if name == "EmulatorStatus" and int(values.get("tick", "0")) <= 0:
            problems.append("EmulatorStatus.tick not moving")
        if name == "RigTiming" and values:
            p50, p99, mx = (float(values.get(k, "nan")) for k in ("cycle_latency_p50_s", "cycle_latency_p99_s", "cycle_latency_max_s"))
            if not 0 < p50 <= p99 <= mx:
                problems.append(f"RigTiming latencies p50 {p50} p99 {p99} max {mx}")
    assert not problems, "; ".join(problems) + "\n" + open(path).read()
    for name in SCHEDULE:
        r = rows[name]
        print(f"{name}: {r['Hz / DBC']} Hz, frames {r['Frames']}, E2E {r['E2E']}, gaps {r['Gaps']}, errors {r['Errors']}")
    print(f"{len(SCHEDULE)} messages live, {frames_of(title)} frames on the bus")


def paused(a, b):
    ta, ra = parse(a)
    tb, rb = parse(b)
    assert "PAUSED" in ta and "PAUSED" in tb, (ta, tb)
    assert open(a).read() == open(b).read(), "the paused screen changed"
    print(f"paused: two screens 1.5 s apart identical ({frames_of(ta)} frames)")


def resumed(a, b):
    ta, _ = parse(a)
    tb, _ = parse(b)
    assert "PAUSED" not in tb, tb
    assert frames_of(tb) > frames_of(ta), (ta, tb)
    print(f"resumed: {frames_of(ta)} -> {frames_of(tb)} frames")


def filtered(path, *names):
    title, rows = parse(path)
    assert sorted(rows) == sorted(names), (sorted(rows), title)
    print(f"filter {title.split('filter: ')[-1].strip()}: {', '.join(rows)} only")


if __name__ == "__main__":
    {"live": live, "paused": paused, "resumed": resumed, "filtered": filtered}[sys.argv[1]](*sys.argv[2:])
