# The HIL loop as three processes on vcan0: plant-emulator (lockstep), rig run and rig log.
# 20 s simulated per run on the same track seed, passive then nonfragile H-inf: the lateral
# acceleration must drop, every tick must get a valid command, and the MCAP must hold one
# RigState per daemon cycle with none missed.
set -eu
# Whatever this case started in the background goes with it.
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
run_loop() { # run_loop NAME CONTROLLER
  loop_config "$RESULTS/$1.toml" "$2"
  RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/$1.mcap" --config "$RESULTS/$1.toml" 2> "$RESULTS/$1-log.txt" &
  local logger=$!
  "$RIG_BIN" run --config "$RESULTS/$1.toml" 2> "$RESULTS/$1-daemon.txt" &
  local daemon=$!
  sleep 2
  "$PLANT_BIN" run --bus socketcan:vcan0 --clock lockstep --duration 20 --seed 5 \
    --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/$1-emulator.txt"
  kill -TERM "$daemon"; wait "$daemon"
  sleep 1
  kill -INT "$logger"; wait "$logger"
  sed "s/^/FIGURE $1: /" "$RESULTS/$1-emulator.txt"
  grep -E "^cycles|latency|sensor frames" "$RESULTS/$1-daemon.txt" | sed "s/^/FIGURE $1 daemon: /"
  sed "s/^/FIGURE $1 /" "$RESULTS/$1-log.txt" | grep "rig log:" || true
}
run_loop passive passive
run_loop nonfragile nonfragile_hinf
"$PY" "$ROOT/tests/vcan/check_loop.py" "$RESULTS"
