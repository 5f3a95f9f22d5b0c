# Our frames on a real CAN stack, seen by tools nobody here wrote: candump captures `rig tour`
# on vcan0, cantools decodes every captured frame, and crcmod checks each E2E CRC.
set -euo pipefail
. "$ROOT/tests/vcan/lib.sh"
log=$RESULTS/tour-capture.log
candump_start "$log" vcan0
"$RIG_BIN" tour --bus socketcan:vcan0
# One frame per DBC message; candump has written them all before it is stopped.
caught_up 30 "$log" "$(grep -c '^BO_ ' "$ROOT/dbc/railrig.dbc")" || true
candump_stop
"$PY" "$ROOT/tests/vcan/check_tour_capture.py" "$ROOT/dbc/railrig.dbc" "$log"
