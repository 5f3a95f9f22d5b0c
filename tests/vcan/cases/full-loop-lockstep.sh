# The HIL loop as three processes on one bus: plant-emulator (lockstep), rig run and rig log.
# 20 s simulated per run on the same track seed, passive (vcan0) and nonfragile H-inf (vcan1)
# side by side, each with its own iceoryx2 service (the VM has two CPUs): the lateral
# acceleration must drop, every tick must get a valid command, and the MCAP must hold one
# RigState per daemon cycle with none missed.
set -euo pipefail
# Whatever this case started in the background goes with it.
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
run_loop passive passive vcan0 20 semi-active > "$RESULTS/passive-figures.txt" &
passive=$!
run_loop nonfragile nonfragile_hinf vcan1 20 semi-active > "$RESULTS/nonfragile-figures.txt" &
nonfragile=$!
rc=0
wait "$passive" || rc=$?
wait "$nonfragile" || rc=$?
cat "$RESULTS/passive-figures.txt" "$RESULTS/nonfragile-figures.txt"
[ "$rc" = 0 ] || { echo "a run failed ($rc)"; exit 1; }
"$PY" "$ROOT/tests/vcan/check_loop.py" "$RESULTS" passive nonfragile 20000 0.97
