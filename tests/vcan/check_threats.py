"""Checks the EN 50159 case: every threat `rig inject` applied was detected and counted by the
daemon in the right E2E category, and the daemon reacted as designed: a single bad or missing
frame is ignored (value held, stays Active: the debounce is 3 invalid cycles), a delay longer
than the sensor timeout and a burst of 5 corrupted frames send it to fail-safe, from which it
recovers. States come from the MCAP `rig log` wrote (official mcap reader); injection times from
`rig inject` (CLOCK_MONOTONIC, the same clock as RigState.t_sensor_ns)."""
import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
import rigmcap  # noqa: E402  (JSON or CDR channels, by the official decoders)

res = Path(sys.argv[1])
ACTIVE, FAILSAFE = 2, 3
F_TIMEOUT, F_E2E = 1 << 0, 1 << 1

inj = []
for line in (res / "th-inject.txt").read_text().splitlines():
    m = re.match(r"inject (\w+) SensorFront frame (\d+) t_ns (\d+)", line)
    if m:
        inj.append((m.group(1), int(m.group(2)), int(m.group(3))))
states = sorted((d for _, d in rigmcap.topic(res / "th.mcap", "/rig/state")), key=lambda s: s["cycle"])
# The daemon's --summary-json: E2E verdicts by kind, front and rear together.
kinds = json.loads((res / "th-daemon.json").read_text())["e2e_by_kind"]

# Burst steps are logged frame by frame: keep the first of each run.
steps = []
for name, frame, t in inj:
    if steps and steps[-1][0] == name and frame == steps[-1][2] + steps[-1][3]:
        steps[-1][3] += 1
    else:
        steps.append([name, t, frame, 1])
want = ["repetition", "deletion", "insertion", "resequencing", "corruption", "masquerade", "delay", "corruption"]
assert [s[0] for s in steps] == want, steps
assert steps[-1][3] == 5, steps[-1]


def first_at(t):
    return next(i for i, s in enumerate(states) if s["t_sensor_ns"] >= t)


for k, (name, t, frame, count) in enumerate(steps):
    i = first_at(t)
    before = states[i - 1]
    assert before["mode"] == ACTIVE, f"{name}@{frame}: daemon not Active before the threat (mode {before['mode']})"
    end = first_at(steps[k + 1][1]) if k + 1 < len(steps) else len(states)
    after = states[i:end]
    if name == "delay" or count > 1:
        cause = F_TIMEOUT if name == "delay" else F_E2E
        fs = next((j for j, s in enumerate(after) if s["mode"] == FAILSAFE), None)
        assert fs is not None, f"{name}*{count}@{frame}: no fail-safe"
        assert after[fs]["faults"] & cause, f"{name}: fail-safe for faults {after[fs]['faults']:#x}"
        back = next((j for j, s in enumerate(after[fs:]) if s["mode"] == ACTIVE), None)
        assert back is not None, f"{name}: never Active again"
        print(f"FIGURE {name}{'*%d' % count if count > 1 else ''}@{frame}: fail-safe {fs} cycles after, "
              f"cause {after[fs]['faults']:#x}; Active again after {back} cycles in fail-safe")
    else:
        window = after[:100]
        assert all(s["mode"] == ACTIVE for s in window), f"{name}@{frame}: left Active: {[s['mode'] for s in window]}"
        flagged = [j for j, s in enumerate(window[:10]) if s["faults"] & F_E2E]
        if name != "deletion":
            assert flagged, f"{name}@{frame}: no cycle flagged E2E"
        print(f"FIGURE {name}@{frame}: ignored (Active for the next 100 cycles), "
              f"E2E fault flagged in {len(flagged)} cycle(s)")

# Each threat in its category. Frames refused or withheld leave a gap the next intact frame
# reports as lost: deletion 1, resequencing 1 (the overtaking frame), corruption 1, masquerade 1,
# the burst 5.
assert kinds["repeated"] == 1, kinds
assert kinds["out_of_order"] == 1, kinds
assert kinds["crc"] == 1 + 1 + 1 + 5, kinds      # insertion, corruption, masquerade, burst
assert kinds["wrong_length"] == 0, kinds
assert kinds["lost"] == 1 + 1 + 1 + 1 + 5, kinds
assert kinds["late"] >= 2, kinds                 # the delay holds both streams back; a VM pause past the timeout adds more
print(f"FIGURE daemon E2E verdicts: {kinds}")
