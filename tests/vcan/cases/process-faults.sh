# Process faults on vcan0: the emulator killed -> the daemon's timer commands fail-safe (mode
# FailSafe, the passive current, at 10 Hz) within its sensor timeout; the daemon killed -> the
# emulated damper drivers fall back to their fail-safe current after their command timeout.
# (Interface down/up is in tests/vcan/wip/: not yet reliable under TCG, see README there.)
set -eu
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
loop_config "$RESULTS/pf.toml" nonfragile_hinf 50
RUST_LOG=info "$RIG_BIN" run --config "$RESULTS/pf.toml" 2> "$RESULTS/pf-daemon.txt" &
daemon=$!
sleep 1
"$PLANT_BIN" run --bus socketcan:vcan0 --clock lockstep --duration 600 --seed 2 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/pf-emulator1.txt" &
emu=$!
sleep 20
grep -E 'mode change' "$RESULTS/pf-daemon.txt" | tail -2 | sed 's/^/FIGURE before the kill: /'
candump -r 8388608 -L vcan0,110:7FF > "$RESULTS/pf-commands.log" &
dump=$!
sleep 1
kill -KILL "$emu"; wait "$emu" 2>/dev/null || true
sleep 2
kill "$dump"; wait "$dump" 2>/dev/null || true
# After the kill the daemon's commands are FailSafe at 0.6 A, about 10 per second.
"$PY" - "$ROOT/dbc/railrig.dbc" "$RESULTS/pf-commands.log" <<'PY'
import sys, cantools
db = cantools.database.load_file(sys.argv[1])
rows = [l.split() for l in open(sys.argv[2]) if l.strip()]
msgs = [(float(t.strip("()")), db.decode_message(0x110, bytes.fromhex(f.split("#")[1]))) for t, _, f in rows]
tail = [m for m in msgs if m[0] >= msgs[-1][0] - 1.0]
assert len(tail) >= 5 and all(str(m["rig_mode"]) == "FailSafe" and abs(m["current_front_a"] - 0.6) < 1e-9 for _, m in tail), tail
print(f"FIGURE emulator killed: {len(tail)} commands in the last second, all FailSafe at 0.6 A ({len(msgs)} captured)")
PY
grep -c 'to="FailSafe"' "$RESULTS/pf-daemon.txt" | sed 's/^/FIGURE daemon fail-safe entries logged: /'

# The daemon killed while a real-time emulator runs: its drivers go fail-safe after 20 ms.
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 8 --seed 3 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/pf-emulator2.txt" &
emu=$!
sleep 4
kill -KILL "$daemon"; wait "$daemon" 2>/dev/null || true
wait "$emu"
sed 's/^/FIGURE daemon killed: /' "$RESULTS/pf-emulator2.txt"
grep -Eq 'fail-safe ticks [1-9]' "$RESULTS/pf-emulator2.txt"
