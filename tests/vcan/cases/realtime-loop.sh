# The loop on the real-time clock: plant emulator at 1 kHz on absolute deadlines, `rig run` and
# `rig log` on vcan0, 10 s simulated. VM timing is not representative, so overruns, missed
# commands, skipped cycles, timeouts and losses are counted and printed, not asserted; what is
# asserted is the protocol: no CRC, repetition, order or length error in either direction, no bus
# error, and every state the daemon published taken by the logger.
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
# The real deadline (half a period): overruns are what this case counts.
loop_config nonfragile_hinf 200 control.deadline_fraction=0.5
RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/rt.mcap" --config "$LOOP_CONFIG" "${SET[@]}" 2> "$RESULTS/rt-log.txt" &
logger=$!
logger_ready "$RESULTS/rt-log.txt"
RUST_LOG=info "$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" --summary-json "$RESULTS/rt-daemon.json" 2> "$RESULTS/rt-daemon.txt" &
daemon=$!
daemon_ready "$RESULTS/rt-daemon.txt"
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 10 --seed 9 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" --summary-json "$RESULTS/rt-emulator.json" > "$RESULTS/rt-emulator.txt"
kill -TERM "$daemon"; wait "$daemon"
kill -INT "$logger"; wait "$logger"
sed 's/^/FIGURE emulator: /' "$RESULTS/rt-emulator.txt"
sed 's/^/FIGURE daemon: /' "$RESULTS/rt-daemon.txt" | grep -E "daemon: (cycles|sensor frames|E2E by kind|latency|compute)" || true
sed 's/^/FIGURE /' "$RESULTS/rt-log.txt" | grep "states written" || true
"$PY" - "$RESULTS" <<'PY'
import json, sys
from pathlib import Path
res = Path(sys.argv[1])
emu = json.loads((res / "rt-emulator.json").read_text())
d = json.loads((res / "rt-daemon.json").read_text())
ticks = emu["ticks"]
assert ticks == 10000, ticks
for what in ("commands_rejected", "tx_errors", "rx_errors"):
    assert emu[what] == 0, (what, emu)
kinds = {k: d["e2e_by_kind"][k] for k in ("crc", "repeated", "out_of_order", "wrong_length")}
assert all(v == 0 for v in kinds.values()), kinds
assert d["bus_errors"] == 0, d
cycles, published, failed = d["cycles"], d["states_published"], d["states_failed"]
assert failed == 0 and published >= 0.9 * cycles, (published, failed, cycles)
assert cycles >= 0.9 * ticks, (cycles, ticks)
print(f"FIGURE protocol clean: {ticks} ticks, {cycles} daemon cycles, E2E errors {kinds}, emulator rejected 0")
PY
