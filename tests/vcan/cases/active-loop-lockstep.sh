# The active setting as three processes per bus: plant-emulator with active actuators beside the
# passive dampers (ActuatorCommand forces, lag and limits), rig run with actuator = active, and
# rig log; 10 s simulated, zero force (passive law, vcan0) against the paper's law, nonfragile
# H-inf from gains/active (vcan1), on the same track seed: every tick commanded by force, the
# ride better, one RigState per cycle in the MCAP.
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
run_loop active-passive passive vcan0 10 active > "$RESULTS/active-passive-figures.txt" &
passive=$!
run_loop active-nonfragile nonfragile_hinf vcan1 10 active > "$RESULTS/active-nonfragile-figures.txt" &
controlled=$!
rc=0
wait "$passive" || rc=$?
wait "$controlled" || rc=$?
cat "$RESULTS/active-passive-figures.txt" "$RESULTS/active-nonfragile-figures.txt"
[ "$rc" = 0 ] || { echo "a run failed ($rc)"; exit 1; }
"$PY" "$ROOT/tests/vcan/check_loop.py" "$RESULTS" active-passive active-nonfragile 10000 0.9 --active
