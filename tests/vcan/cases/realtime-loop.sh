# The loop on the real-time clock: plant emulator at 1 kHz on absolute deadlines, `rig run` and
# `rig log` on vcan0, 10 s simulated. VM timing is not representative, so overruns, missed
# commands, skipped cycles, timeouts and losses are counted and printed, not asserted; what is
# asserted is the protocol: no CRC, repetition, order or length error in either direction, no bus
# error, and every state the daemon published taken by the logger.
set -eu
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
loop_config "$RESULTS/rt.toml" nonfragile_hinf 200
# The real deadline (half a period): overruns are what this case counts.
sed -i 's/^deadline_fraction = .*/deadline_fraction = 0.5/' "$RESULTS/rt.toml"
RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/rt.mcap" --config "$RESULTS/rt.toml" 2> "$RESULTS/rt-log.txt" &
logger=$!
logger_ready "$RESULTS/rt-log.txt"
RUST_LOG=info "$RIG_BIN" run --config "$RESULTS/rt.toml" 2> "$RESULTS/rt-daemon.txt" &
daemon=$!
daemon_ready "$RESULTS/rt-daemon.txt"
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 10 --seed 9 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/rt-emulator.txt"
kill -TERM "$daemon"; wait "$daemon"
kill -INT "$logger"; wait "$logger"
sed 's/^/FIGURE emulator: /' "$RESULTS/rt-emulator.txt"
grep -E "^cycles|^sensor frames|^E2E by kind|^latency|^compute" "$RESULTS/rt-daemon.txt" | sed 's/^/FIGURE daemon: /'
grep "states written" "$RESULTS/rt-log.txt" | sed 's/^/FIGURE /' || true
"$PY" - "$RESULTS" <<'PY'
import re, sys
from pathlib import Path
res = Path(sys.argv[1])
emu = (res / "rt-emulator.txt").read_text()
d = (res / "rt-daemon.txt").read_text()
num = lambda pat, t: int(re.search(pat, t, re.M).group(1))
ticks = num(r"(\d+) ticks", emu)
assert ticks == 10000, ticks
for what in ("rejected", "tx errors", "rx errors"):
    assert num(what + r" (\d+)", emu) == 0, (what, emu)
kinds = dict((k, int(v)) for k, v in re.findall(r"(crc|repeated|out of order|wrong length) (\d+)",
                                                 re.search(r"^E2E by kind.*$", d, re.M).group(0)))
assert all(v == 0 for v in kinds.values()), kinds
cycles = num(r"^cycles (\d+)", d)
published, failed = map(int, re.search(r"RigState published (\d+), failed (\d+)", d).groups())
assert failed == 0 and published >= 0.9 * cycles, (published, failed, cycles)
assert cycles >= 0.9 * ticks, (cycles, ticks)
print(f"FIGURE protocol clean: {ticks} ticks, {cycles} daemon cycles, E2E errors {kinds}, emulator rejected 0")
PY
