# See README.md in this folder. Run by hand: tests/vcan/run.sh needs it under cases/.
set -eu
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
loop_config "$RESULTS/ld.toml" nonfragile_hinf 50
RUST_LOG=info "$RIG_BIN" run --config "$RESULTS/ld.toml" 2> "$RESULTS/ld-daemon.txt" &
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 600 --seed 4 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/ld-emulator.txt" 2>&1 &
wait_for 150 grep -q 'to="Active"' "$RESULTS/ld-daemon.txt"
ip link set vcan0 down; sleep 2; ip link set vcan0 up
wait_for 150 sh -c "grep -c 'to=\"Active\"' '$RESULTS/ld-daemon.txt' | grep -q '^[2-9]'"
grep -q 'bus receive failed\|sending a frame failed' "$RESULTS/ld-daemon.txt"
