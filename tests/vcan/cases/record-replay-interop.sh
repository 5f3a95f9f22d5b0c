# Recording and replay against can-utils on vcan0/vcan1: canplayer plays a log rig record wrote
# and rig record captures it again bit-exactly; rig replay's output captured by candump -l
# matches the source; cangen traffic at the sensor frame rate recorded by rig record with zero loss.
set -euo pipefail
# Whatever this case started in the background goes with it.
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
src=$RESULTS/src.log
# A source recording: the emulator on vcan0 for 1 s of ticks (slower than real time in a TCG VM),
# recorded by rig record (candump format) until the emulator is done, then stopped by SIGINT
# (it drains the socket first): it holds every frame the emulator says it sent.
"$RIG_BIN" record --bus socketcan:vcan0 --out "$src" --for 300 --rcvbuf 8388608 2> "$RESULTS/rec1.txt" &
rec=$!
recorder_ready "$RESULTS/rec1.txt"
"$PLANT_BIN" run --bus socketcan:vcan0 --clock realtime --duration 1 --vehicle "$ROOT/plant-emulator/vehicles/default.toml" \
  --summary-json "$RESULTS/emu1.json" > "$RESULTS/emu1.txt"
kill -INT "$rec"
wait "$rec"
n=$(wc -l < "$src")
sent=$(frames_sent "$RESULTS/emu1.json")
grep -v "recording" "$RESULTS/rec1.txt" | sed 's/^/FIGURE /'
echo "FIGURE emulator: $sent frames sent, $n recorded"
[ "$n" -eq "$sent" ] && [ "$n" -gt 1000 ]

# canplayer plays it onto vcan1 (vcan1=vcan0); rig record captures it again.
"$RIG_BIN" record --bus socketcan:vcan1 --out "$RESULTS/again.mcap" --count "$n" --for 120 --rcvbuf 8388608 2> "$RESULTS/rec2.txt" &
rec=$!
recorder_ready "$RESULTS/rec2.txt"
canplayer -I "$src" vcan1=vcan0
wait "$rec"
grep -v "recording" "$RESULTS/rec2.txt" | sed 's/^/FIGURE canplayer -> rig record: /'
"$RIG_BIN" convert "$RESULTS/again.mcap" "$RESULTS/again.log"
cut -d' ' -f3 "$src" > "$RESULTS/src.frames"
cut -d' ' -f3 "$RESULTS/again.log" > "$RESULTS/again.frames"
cmp "$RESULTS/src.frames" "$RESULTS/again.frames"
echo "FIGURE canplayer -> rig record: $n frames bit-exact, same order"

# rig replay onto vcan1, captured by candump -l: same frames; timing error printed.
candump_start "$RESULTS/replayed.log" vcan1
"$RIG_BIN" replay "$src" --map vcan1=vcan0 > "$RESULTS/replay.txt" 2>&1 || { cat "$RESULTS/replay.txt"; exit 1; }
caught_up 60 "$RESULTS/replayed.log" "$n" || true
candump_stop
sed 's/^/FIGURE /' "$RESULTS/replay.txt"
cut -d' ' -f3 "$RESULTS/replayed.log" > "$RESULTS/replayed.frames"
cmp "$RESULTS/src.frames" "$RESULTS/replayed.frames" || { wc -l "$RESULTS/src.frames" "$RESULTS/replayed.frames"; diff "$RESULTS/src.frames" "$RESULTS/replayed.frames" | head; exit 1; }
echo "FIGURE rig replay -> candump: $n frames bit-exact, same order"
"$PY" - "$src" "$RESULTS/replayed.log" <<'PY'
import sys
def t(p): return [float(l.split()[0].strip("()")) for l in open(p) if l.strip()]
a, b = t(sys.argv[1]), t(sys.argv[2])
ga = [y - x for x, y in zip(a, a[1:])]; gb = [y - x for x, y in zip(b, b[1:])]
d = sorted(abs(x - y) for x, y in zip(ga, gb))
print(f"FIGURE replay inter-frame gap error vs source: median {d[len(d)//2]*1e6:.0f} us, p99 {d[len(d)*99//100]*1e6:.0f} us (VM timing)")
PY

# cangen at the sensor frame rate (2 frames/ms: gap 0.5 ms), 10000 frames, recorded with zero loss.
"$RIG_BIN" record --bus socketcan:vcan0 --out "$RESULTS/cangen.mcap" --filter 100 --count 10000 --for 120 --rcvbuf 8388608 \
  --summary-json "$RESULTS/rec3.json" 2> "$RESULTS/rec3.txt" &
rec=$!
recorder_ready "$RESULTS/rec3.txt"
cangen vcan0 -g 0.5 -n 10000 -I 100 -L 8 -D i
wait "$rec"
grep -v "recording" "$RESULTS/rec3.txt" | sed 's/^/FIGURE cangen -> rig record: /'
[ "$(json_field "$RESULTS/rec3.json" frames)" -eq 10000 ] && [ "$(json_field "$RESULTS/rec3.json" lost)" -eq 0 ]

# Recorded stamps never go backwards (a per-frame clock conversion once did, 1-3 times per
# 5000 frames): the emulator's source log and the cangen recording.
"$RIG_BIN" convert "$RESULTS/cangen.mcap" "$RESULTS/cangen.log"
"$PY" - "$src" "$RESULTS/cangen.log" <<'PY'
import sys
for p in sys.argv[1:]:
    t = [int(l.split()[0].strip("()").replace(".", "")) for l in open(p) if l.strip()]
    back = [(k, a - b) for k, (a, b) in enumerate(zip(t, t[1:])) if b < a]
    print(f"FIGURE {p.rsplit('/', 1)[1]}: {len(t)} stamps, {len(back)} going backwards")
    assert not back, back[:5]
PY

# Remote (RTR) frames: counted and reported, not silently dropped (both formats keep data frames).
"$RIG_BIN" record --bus socketcan:vcan0 --out "$RESULTS/rtr.log" --count 2 --for 60 --summary-json "$RESULTS/rec4.json" 2> "$RESULTS/rec4.txt" &
rec=$!
recorder_ready "$RESULTS/rec4.txt"
cansend vcan0 123#R
cansend vcan0 123#11
cansend vcan0 456#R
cansend vcan0 456#22
wait "$rec"
grep -v "recording" "$RESULTS/rec4.txt" | sed 's/^/FIGURE RTR: /'
"$PY" - "$RESULTS/rec4.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
got = {k: s[k] for k in ("frames", "filtered", "lost", "not_data")}
assert got == {"frames": 2, "filtered": 0, "lost": 0, "not_data": 2}, got
PY

# A downed interface: a warning at the start and at the end, not a silent empty recording.
ip link set vcan1 down
"$RIG_BIN" record --bus socketcan:vcan1 --out "$RESULTS/down.log" --for 1 --summary-json "$RESULTS/rec5.json" 2> "$RESULTS/rec5.txt" || true
ip link set vcan1 up
sed 's/^/FIGURE link down: /' "$RESULTS/rec5.txt"
grep -q "warning: vcan1 is down" "$RESULTS/rec5.txt"
grep -q "warning: no frame recorded (the interface was down)" "$RESULTS/rec5.txt"
[ "$(json_field "$RESULTS/rec5.json" link_down)" = True ] && [ "$(json_field "$RESULTS/rec5.json" frames)" -eq 0 ]
