# Process faults on vcan0: the logger killed -> the loop goes on (every command Active, its E2E
# counter without a gap across the kill); the emulator killed -> the daemon's timer commands
# fail-safe (mode FailSafe, the passive current, at 10 Hz) within its sensor timeout; the daemon
# killed -> the emulated damper drivers fall back to their fail-safe current after their command
# timeout. (Interface down/up: link-down-up.sh.)
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
loop_config nonfragile_hinf 200
RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/pf.mcap" 2> "$RESULTS/pf-log.txt" &
logger=$!
logger_ready "$RESULTS/pf-log.txt"
RUST_LOG=info "$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" --summary-json "$RESULTS/pf-daemon.json" 2> "$RESULTS/pf-daemon.txt" &
daemon=$!
daemon_ready "$RESULTS/pf-daemon.txt"
"$PLANT_BIN" run --bus socketcan:vcan0 --clock lockstep --duration 60 --seed 2 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/pf-emulator1.txt" &
emu=$!
wait_for 120 grep -q 'to="Active"' "$RESULTS/pf-daemon.txt"
# Each wait below is for commands seen on the bus (candump's lines), not for a guessed time.
cmds=$RESULTS/pf-commands.log
candump_start "$cmds" vcan0,110:7FF
caught_up 60 "$cmds" 500 || { echo "fewer than 500 commands captured"; exit 1; }
kill -KILL "$logger"; wait "$logger" 2>/dev/null || true
t_logger=$(date +%s.%N)
wait_for 60 stamped_after "$cmds" "$t_logger" 1000 || { echo "the loop stopped after the logger kill"; exit 1; }
grep -E 'mode change' "$RESULTS/pf-daemon.txt" | tail -2 | sed 's/^/FIGURE before the emulator kill: /'
t_emu=$(date +%s.%N)
kill -KILL "$emu"; wait "$emu" 2>/dev/null || true
# The fail-safe commands come at 10 Hz once the sensor timeout (200 ms) has passed: 15 stamped
# from 0.5 s after the kill on span 1.5 s.
t_after=$("$PY" -c "print($t_emu + 0.5)")
wait_for 60 stamped_after "$cmds" "$t_after" 15 || { echo "no fail-safe commands after the emulator kill"; exit 1; }
candump_stop
# After the kill the daemon's commands are FailSafe at 0.6 A, about 10 per second.
"$PY" - "$ROOT/dbc/railrig.dbc" "$RESULTS/pf-commands.log" "$t_logger" "$t_emu" <<'PY'
import sys, cantools
db = cantools.database.load_file(sys.argv[1])
t_logger, t_emu = float(sys.argv[3]), float(sys.argv[4])
rows = [l.split() for l in open(sys.argv[2]) if l.strip()]
msgs = [(float(t.strip("()")), db.decode_message(0x110, bytes.fromhex(f.split("#")[1]))) for t, _, f in rows]
# The logger's death does not touch the loop: from 2 s before it to the emulator kill, every
# command is Active and its counter runs on without a gap.
live = [m for t, m in msgs if t < t_emu]
around = [m for t, m in msgs if t < t_emu and t >= t_logger - 2.0]
after = [m for t, m in msgs if t_logger <= t < t_emu]
assert len(after) > 50, len(after)
assert all(str(m["rig_mode"]) == "Active" for m in around), [str(m["rig_mode"]) for m in around if str(m["rig_mode"]) != "Active"][:5]
gaps = sum(1 for a, b in zip(live, live[1:]) if (b["e2e_counter"] - a["e2e_counter"]) % 16 != 1)
assert gaps == 0, f"{gaps} gaps in the command counter"
print(f"FIGURE logger killed: {len(after)} commands after it until the emulator kill, all Active, counter without a gap")
tail = [m for m in msgs if m[0] >= msgs[-1][0] - 1.0]
assert len(tail) >= 5 and all(str(m["rig_mode"]) == "FailSafe" and abs(m["current_front_a"] - 0.6) < 1e-9 for _, m in tail), tail
first_fs = next(t for t, m in msgs if t >= t_emu and str(m["rig_mode"]) == "FailSafe")
print(f"FIGURE emulator killed: first FailSafe command {(first_fs - t_emu) * 1000:.0f} ms after the kill (sensor timeout 200 ms); "
      f"{len(tail)} commands in the last second, all FailSafe at 0.6 A ({len(msgs)} captured)")
PY
echo "FIGURE daemon fail-safe entries logged: $(grep -c 'to="FailSafe"' "$RESULTS/pf-daemon.txt" || true)"

# The daemon killed while a real-time emulator runs: its drivers go fail-safe after 20 ms. The
# kill comes once the daemon commands the new emulator (its commands seen on the bus).
candump_start "$RESULTS/pf-commands2.log" vcan0,110:7FF
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 8 --seed 3 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" --summary-json "$RESULTS/pf-emulator2.json" > "$RESULTS/pf-emulator2.txt" &
emu=$!
caught_up 60 "$RESULTS/pf-commands2.log" 300 || { echo "the daemon did not command the second emulator"; exit 1; }
kill -KILL "$daemon"; wait "$daemon" 2>/dev/null || true
candump_stop
wait "$emu"
sed 's/^/FIGURE daemon killed: /' "$RESULTS/pf-emulator2.txt"
ticks=$(json_field "$RESULTS/pf-emulator2.json" failsafe_ticks)
echo "FIGURE daemon killed: the emulator's drivers in fail-safe for $ticks ticks"
[ "$ticks" -gt 0 ]
