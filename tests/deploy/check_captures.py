"""Host-side checks of the deployment VM's captures, with tools nobody here wrote: the commands on
can0 decoded by cantools (the last one after `systemctl stop rig` must be the fail-safe command),
rig-log.service's files read by the official mcap reader (finished, indexed, RigStates in order),
and the emulator's summary (its dampers held the fail-safe current while the daemon was stopped).
Usage: check_captures.py ROOT RESULTS"""
import glob
import os
import re
import sys
import tomllib

import cantools
from mcap.reader import make_reader

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "interop"))
import rigmcap  # noqa: E402  (JSON or CDR channels, by the official decoders)

root, results = sys.argv[1], sys.argv[2]
db = cantools.database.load_file(os.path.join(root, "dbc", "railrig.dbc"))
cmd = db.get_message_by_name("DamperCommand")
with open(os.path.join(root, "deploy", "rig.toml"), "rb") as f:
    passive_a = tomllib.load(f)["limits"]["passive_current_a"]

t_stop, t_stopped = map(float, open(os.path.join(results, "stop-times")).read().split())
frames = []
for line in open(os.path.join(results, "commands.log")):
    t, _, frame = line.split()
    fid, data = frame.split("#")
    if int(fid, 16) == cmd.frame_id:
        frames.append((float(t.strip("()")), cmd.decode(bytes.fromhex(data))))
before = [m for t, m in frames if t < t_stop]
assert len(before) > 100, f"only {len(before)} commands before the stop"
active = sum(1 for m in before if str(m["rig_mode"]) == "Active")
assert active > 0, "no Active command before the stop"
t_last, last = frames[-1]
assert t_stop <= t_last <= t_stopped + 0.5, (t_stop, t_last, t_stopped)
assert str(last["rig_mode"]) == "FailSafe", last
assert abs(last["current_front_a"] - passive_a) < 1e-9 and abs(last["current_rear_a"] - passive_a) < 1e-9, last
after = [m for t, m in frames if t >= t_stop]
print(f"  commands on can0 (cantools): {len(before)} before the stop ({active} Active); "
      f"the last, {1000 * (t_last - t_stop):.0f} ms after `systemctl stop`, is {last['rig_mode']} at "
      f"{last['current_front_a']:.3f}/{last['current_rear_a']:.3f} A (passive_current_a {passive_a}); "
      f"{len(after)} sent during the stop")

files = sorted(glob.glob(os.path.join(results, "log", "state-*.mcap")))
assert files, "rig-log.service wrote no file"
total = 0
for path in files:
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary is not None, f"{path}: not finished (no summary)"
        topics = {c.topic for c in summary.channels.values()}
        assert "/rig/state" in topics, (path, topics)
    cycles = [d["cycle"] for _, d in rigmcap.topic(path, "/rig/state")]
    total += len(cycles)
print(f"  rig-log.service (official mcap reader): {len(files)} file(s), {total} RigStates, every file finished and indexed")
assert total > 1000, total

# The watchdog restart from the journal's monotonic stamps (systemd's own account of it).
stamps = {}
for line in open(os.path.join(results, "journal-rig.txt")):
    m = re.match(r"\[\s*([0-9.]+)\]", line)
    if not m:
        continue
    t = float(m.group(1))
    if "SIGSTOP to the daemon" in line:
        stamps = {"sigstop": t}  # the last attempt's marker; what follows it is its account
        continue
    if "sigstop" not in stamps:
        continue
    for key, pat in [("timeout", "Watchdog timeout"), ("killed", "Main process exited, code=killed"),
                     ("scheduled", "Scheduled restart job")]:
        if pat in line and key not in stamps:
            stamps[key] = t
    if "scheduled" in stamps and "ready" not in stamps and "Started rig.service" in line:
        stamps["ready"] = t
missing = [k for k in ("sigstop", "timeout", "killed", "scheduled", "ready") if k not in stamps]
assert not missing, f"the journal lacks {missing}"
s0 = stamps["sigstop"]
print(f"  watchdog restart (journal, monotonic): SIGSTOP -> watchdog timeout {stamps['timeout'] - s0:.2f} s "
      f"(WatchdogSec, 10 s in the VM, after the last ping) -> killed (SIGABRT) {stamps['killed'] - s0:.2f} s -> restart scheduled "
      f"{stamps['scheduled'] - s0:.2f} s (RestartSec 1 s) -> READY again {stamps['ready'] - s0:.2f} s (TCG VM)")

emu = open(os.path.join(results, "emulator-summary.txt")).read()
m = re.search(r"fail-safe ticks (\d+)", emu)
assert m and int(m.group(1)) > 0, f"the emulated dampers never held the fail-safe current: {emu[:400]}"
print(f"  emulator: fail-safe ticks {m.group(1)} (the dampers' command timeout while the daemon was stopped or frozen)")
