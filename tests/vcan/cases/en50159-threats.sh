# The seven EN 50159 threats on a real bus: `rig inject` sits between the plant emulator (vcan1)
# and the daemon (vcan0), forwards every frame both ways and attacks the SensorFront stream at
# planned frames, one threat at a time once the daemon is Active, then a burst of corruptions.
# A planned frame is the earliest a threat may hit: each waits until the daemon's last 5 RigStatus
# frames said Active (--wait-active), so a busy machine that sent the daemon to fail-safe on its
# own delays the plan instead of breaking its precondition; the run is 7 s for a plan that ends
# at 3.9 s, room for such delays (the injector fails the case if the plan does not finish).
# Lockstep, with a short emulator wait (30 ms) so that a frame the gateway withholds is seen as
# deleted (counter jump), not as a sensor timeout. check_threats.py holds the expectations.
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
loop_config nonfragile_hinf 200
PLAN="repetition@1500,deletion@1800,insertion@2100,resequencing@2400,corruption@2700,masquerade@3000,delay@3300,corruption*5@3900"
RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/th.mcap" --config "$LOOP_CONFIG" "${SET[@]}" 2> "$RESULTS/th-log.txt" &
logger=$!
logger_ready "$RESULTS/th-log.txt"
RUST_LOG=info "$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" --summary-json "$RESULTS/th-daemon.json" 2> "$RESULTS/th-daemon.txt" &
daemon=$!
"$RIG_BIN" inject --from socketcan:vcan1 --to socketcan:vcan0 --plan "$PLAN" --delay-ms 400 --wait-active 5 \
  > "$RESULTS/th-inject.txt" 2> "$RESULTS/th-inject-err.txt" &
inject=$!
daemon_ready "$RESULTS/th-daemon.txt"
injector_ready "$RESULTS/th-inject-err.txt"
"$PLANT_BIN" run --bus socketcan:vcan1 --clock lockstep --lockstep-wait-ms 30 --duration 7 --seed 7 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/th-emulator.txt"
kill -INT "$inject"; inject_rc=0; wait "$inject" || inject_rc=$?
kill -TERM "$daemon"; wait "$daemon"
kill -INT "$logger"; wait "$logger"
sed 's/^/FIGURE emulator: /' "$RESULTS/th-emulator.txt"
sed 's/^/FIGURE /' "$RESULTS/th-inject-err.txt"
sed 's/^/FIGURE daemon: /' "$RESULTS/th-daemon.txt" | grep -E "daemon: (cycles|sensor frames|E2E by kind)" || true
[ "$inject_rc" = 0 ] || { echo "rig inject failed ($inject_rc)"; exit 1; }
"$PY" "$ROOT/tests/vcan/check_threats.py" "$RESULTS"
