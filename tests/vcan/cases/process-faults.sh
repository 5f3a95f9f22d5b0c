# Process faults on vcan0: the emulator killed -> the daemon goes fail-safe within its timeout
# and keeps commanding the passive current; the daemon killed -> the emulated damper drivers
# fall back to their fail-safe current; vcan0 down and up -> the daemon reports a bus fault,
# goes fail-safe and recovers.
set -eu
# Whatever this case started in the background goes with it.
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
trap 'echo "--- on failure:"; for f in "$RESULTS"/pf-daemon*.txt "$RESULTS"/pf-emulator*.txt; do echo "== $f"; tail -n 15 "$f"; done' ERR
loop_config "$RESULTS/pf.toml" nonfragile_hinf 50
RUST_LOG=info "$RIG_BIN" run --config "$RESULTS/pf.toml" 2> "$RESULTS/pf-daemon.txt" &
daemon=$!
sleep 1
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 600 --seed 2 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/pf-emulator1.txt" &
emu=$!
# Active first (after the 1000-cycle warm-up; the VM's real time is slow).
wait_for 150 grep -q 'to="Active"' "$RESULTS/pf-daemon.txt"
candump -r 8388608 -L vcan0,110:7FF > "$RESULTS/pf-commands.log" &
dump=$!
sleep 1
n0=$(grep -c 'to="FailSafe".*sensor_timeout' "$RESULTS/pf-daemon.txt" || true)
kill -KILL "$emu"; wait "$emu" 2>/dev/null || true
# Fail-safe within the timeout (50 cycles = 50 ms here; the VM's clock is coarse: 5 s allowed).
wait_for 5 sh -c "[ \$(grep -c 'to=\"FailSafe\".*sensor_timeout' '$RESULTS/pf-daemon.txt') -gt $n0 ]"
sleep 1
kill "$dump"; wait "$dump" 2>/dev/null || true
# After the kill the daemon's commands are fail-safe (mode 3) at 0.6 A, at 10 Hz.
"$PY" - "$ROOT/dbc/railrig.dbc" "$RESULTS/pf-commands.log" <<'PY'
import sys, cantools, re
db = cantools.database.load_file(sys.argv[1])
lines = [l.split() for l in open(sys.argv[2]) if l.strip()]
msgs = [(float(t.strip("()")), db.decode_message(0x110, bytes.fromhex(f.split("#")[1]))) for t, _, f in lines]
last = msgs[-5:]
assert all(str(m["rig_mode"]) == "FailSafe" and abs(m["current_front_a"] - 0.6) < 1e-9 for _, m in last), last
print(f"FIGURE emulator killed: last {len(last)} commands FailSafe at 0.6 A ({len(msgs)} commands captured)")
PY
grep 'to="FailSafe"' "$RESULTS/pf-daemon.txt" | tail -1 | sed 's/^/FIGURE daemon: /'

# The daemon killed while the emulator runs: its drivers go fail-safe after their 20 ms timeout.
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 8 --seed 3 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/pf-emulator2.txt" &
emu=$!
sleep 4
kill -KILL "$daemon"; wait "$daemon" 2>/dev/null || true
wait "$emu"
sed 's/^/FIGURE daemon killed: /' "$RESULTS/pf-emulator2.txt"
grep -Eq 'fail-safe ticks [1-9]' "$RESULTS/pf-emulator2.txt"

# vcan0 down and up under a running daemon and emulator (which keeps its vehicle running
# through refused sends, like a real sensor node).
RUST_LOG=info "$RIG_BIN" run --config "$RESULTS/pf.toml" 2> "$RESULTS/pf-daemon2.txt" &
daemon=$!
sleep 1
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 600 --seed 4 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/pf-emulator3.txt" 2>&1 &
emu=$!
wait_for 150 grep -q 'to="Active"' "$RESULTS/pf-daemon2.txt"
ip link set vcan0 down
sleep 2
ip link set vcan0 up
# Recovery: active again after the link came back.
wait_for 150 sh -c "grep -c 'to=\"Active\"' '$RESULTS/pf-daemon2.txt' | grep -q '^[2-9]'"
kill -TERM "$daemon"; wait "$daemon" || true
kill -TERM "$emu"; wait "$emu" 2>/dev/null || true
grep -E 'mode change|bus receive failed|sending a frame failed' "$RESULTS/pf-daemon2.txt" | head -8 | sed 's/^/FIGURE link down\/up: /'
sed 's/^/FIGURE link down\/up emulator: /' "$RESULTS/pf-emulator3.txt"
grep -q 'bus receive failed\|sending a frame failed' "$RESULTS/pf-daemon2.txt"
grep -q 'to="FailSafe"' "$RESULTS/pf-daemon2.txt"
