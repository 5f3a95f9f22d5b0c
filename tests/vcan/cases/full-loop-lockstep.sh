# The HIL loop as three processes on one bus: plant-emulator (lockstep), rig run and rig log.
# 20 s simulated per run on the same track seed, passive (vcan0) and nonfragile H-inf (vcan1)
# side by side, each with its own iceoryx2 service (the VM has two CPUs): the lateral
# acceleration must drop, every tick must get a valid command, and the MCAP must hold one
# RigState per daemon cycle with none missed.
set -eu
# Whatever this case started in the background goes with it.
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
run_loop() { # run_loop NAME CONTROLLER IFACE, in a background subshell that cleans up after itself
  trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
  loop_config "$RESULTS/$1.toml" "$2"
  sed -i -e "s/^spec = .*/spec = \"socketcan:$3\"/" -e "s#^service = .*#service = \"railrig/$1\"#" "$RESULTS/$1.toml"
  RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/$1.mcap" --config "$RESULTS/$1.toml" 2> "$RESULTS/$1-log.txt" &
  local logger=$!
  logger_ready "$RESULTS/$1-log.txt"
  "$RIG_BIN" run --config "$RESULTS/$1.toml" 2> "$RESULTS/$1-daemon.txt" &
  local daemon=$!
  daemon_ready "$RESULTS/$1-daemon.txt"
  "$PLANT_BIN" run --bus "socketcan:$3" --clock lockstep --duration 20 --seed 5 \
    --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/$1-emulator.txt"
  kill -TERM "$daemon"; wait "$daemon"
  kill -INT "$logger"; wait "$logger"
  sed "s/^/FIGURE $1: /" "$RESULTS/$1-emulator.txt"
  grep -E "^cycles|latency|sensor frames" "$RESULTS/$1-daemon.txt" | sed "s/^/FIGURE $1 daemon: /"
  sed "s/^/FIGURE $1 /" "$RESULTS/$1-log.txt" | grep "states written" || true
}
run_loop passive passive vcan0 > "$RESULTS/passive-figures.txt" &
passive=$!
run_loop nonfragile nonfragile_hinf vcan1 > "$RESULTS/nonfragile-figures.txt" &
nonfragile=$!
rc=0
wait "$passive" || rc=$?
wait "$nonfragile" || rc=$?
cat "$RESULTS/passive-figures.txt" "$RESULTS/nonfragile-figures.txt"
[ "$rc" = 0 ] || { echo "a run failed ($rc)"; exit 1; }
"$PY" "$ROOT/tests/vcan/check_loop.py" "$RESULTS"
