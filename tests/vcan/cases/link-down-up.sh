# `ip link set vcan0 down` and up under a running loop: the daemon reports the bus fault, goes
# fail-safe, and recovers (Active again after its recovery cycles) once the link is back.
# Lockstep with a 30 ms emulator wait and a 200-cycle sensor timeout: under TCG the real-time
# emulator cannot hold 1 kHz, and a loop that keeps timing out never sees 200 clean cycles.
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true; ip link set vcan0 up 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
loop_config nonfragile_hinf 200
RUST_LOG=info "$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" --summary-json "$RESULTS/ld-daemon.json" 2> "$RESULTS/ld-daemon.txt" &
daemon=$!
daemon_ready "$RESULTS/ld-daemon.txt"
"$PLANT_BIN" run --bus socketcan:vcan0 --clock lockstep --lockstep-wait-ms 30 --duration 90 --seed 4 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" --summary-json "$RESULTS/ld-emulator.json" > "$RESULTS/ld-emulator.txt" 2>&1 &
emu=$!
active() { grep -c 'to="Active"' "$RESULTS/ld-daemon.txt" || true; }
wait_for 120 sh -c "grep -q 'to=\"Active\"' '$RESULTS/ld-daemon.txt'" || { echo "never Active"; cat "$RESULTS/ld-daemon.txt"; exit 1; }
n_active=$(active)
# A 2 s outage (the sleep is its length, not a wait for something).
ip link set vcan0 down; sleep 2; ip link set vcan0 up
t_up=$SECONDS
wait_for 120 sh -c "[ \$(grep -c 'to=\"Active\"' '$RESULTS/ld-daemon.txt') -gt $n_active ]" || {
  echo "not Active again within 120 s of the link coming back"; tail -n 20 "$RESULTS/ld-daemon.txt"; exit 1; }
echo "FIGURE Active again $((SECONDS - t_up)) s after the link came back"
kill -TERM "$daemon"; wait "$daemon"
kill -INT "$emu"; wait "$emu" || true
grep -E 'bus receive failed|sending a frame failed' "$RESULTS/ld-daemon.txt" | head -2 | sed 's/^/FIGURE reported: /' || true
# The fail-safe entry after the link went down, and its cause (the log line, for the reader).
awk '/to="Active"/ {a++} a >= 1 && /to="FailSafe"/ {print; exit}' "$RESULTS/ld-daemon.txt" | sed 's/^/FIGURE fail-safe: /'
sed 's/^/FIGURE daemon: /' "$RESULTS/ld-daemon.txt" | grep -E "daemon: (cycles|sensor frames)" || true
sed 's/^/FIGURE emulator: /' "$RESULTS/ld-emulator.txt"
# What is asserted comes from the daemon's --summary-json: bus errors counted, at least one
# fail-safe entry besides the one the shutdown commands (the link's), and the daemon Active again
# in between (above).
"$PY" - "$RESULTS/ld-daemon.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["bus_errors"] > 0, d
assert d["failsafe_entries"] >= 2, d  # the link's, then the shutdown's
print(f"FIGURE summary: {d['bus_errors']} bus errors, {d['failsafe_entries']} fail-safe entries, {d['transitions']} mode changes")
PY
