# The plant emulator in real-time mode on vcan0 for 2 s, no controller: candump captures its
# frames; cantools decodes them, crcmod checks every E2E CRC, the counters run without gaps, and
# the emulator reports its overruns (VM timing is not representative: counted, not asserted).
set -euo pipefail
. "$ROOT/tests/vcan/lib.sh"
log=$RESULTS/emulator-capture.log
candump_start "$log" vcan0
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 2 --vehicle "$ROOT/plant-emulator/vehicles/default.toml" \
  --summary-json "$RESULTS/emulator-summary.json" | tee "$RESULTS/emulator-summary.txt"
caught_up 60 "$log" "$(frames_sent "$RESULTS/emulator-summary.json")" || true
candump_stop
sed 's/^/FIGURE /' "$RESULTS/emulator-summary.txt"
"$PY" "$ROOT/tests/vcan/check_emulator_capture.py" "$ROOT/dbc/railrig.dbc" "$log" 2000
