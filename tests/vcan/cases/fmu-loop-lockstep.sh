# railrig's vehicle exported as an FMU and played back by plant-emulator on a real kernel CAN
# bus, lockstep, against rig run and rig log: the same 20 s run (seed, track, nonfragile H-inf)
# on the native plant (vcan0) and on the FMU (vcan1). Every tick commanded, nothing rejected, no
# driver fail-safe, one RigState per cycle, and the ride within 2 % (r.m.s.) of the native
# plant's. Not equal: each daemon starts before its plant, and the FMU plant takes longer to
# start in the VM (its archive extracted, its library loaded) than the 200 ms sensor timeout, so
# its daemon spends its first cycles in fail-safe, which the native one does not (measured: 0.34 %
# apart in r.m.s.). The bit-for-bit comparison of the two plants is `rig sim`'s, in one process
# (tests/interop/test_fmi_vehicle.py). A 30 s lockstep wait: a command missed in a paused VM
# would set the runs apart for no fault of theirs.
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
"$PLANT_BIN" export-fmu --out "$RESULTS/vehicle.fmu" --vehicle "$ROOT/plant-emulator/vehicles/default.toml"
"$PLANT_BIN" run --fmu "$RESULTS/vehicle.fmu" --map "$RESULTS/vehicle.map.toml" --bus socketcan:vcan1 --check \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" --seed 5
run_loop native nonfragile_hinf vcan0 20 semi-active --lockstep-wait-ms 30000 > "$RESULTS/native-figures.txt" &
native=$!
run_loop fmu nonfragile_hinf vcan1 20 semi-active --lockstep-wait-ms 30000 --fmu "$RESULTS/vehicle.fmu" --map "$RESULTS/vehicle.map.toml" \
  > "$RESULTS/fmu-figures.txt" &
fmu=$!
rc=0
wait "$native" || rc=$?
wait "$fmu" || rc=$?
cat "$RESULTS/native-figures.txt" "$RESULTS/fmu-figures.txt"
[ "$rc" = 0 ] || { echo "a run failed ($rc)"; exit 1; }
"$PY" - "$RESULTS" <<'PY'
import json, sys
from pathlib import Path
res = Path(sys.argv[1])
e = {n: json.loads((res / f"{n}-emulator.json").read_text()) for n in ("native", "fmu")}
d = {n: json.loads((res / f"{n}-daemon.json").read_text()) for n in ("native", "fmu")}
for n in ("native", "fmu"):
    assert e[n]["ticks"] == 20000 and e[n]["commands_ok"] == 20000, (n, e[n])
    assert e[n]["commands_rejected"] == 0 and e[n]["failsafe_ticks"] == 0, (n, e[n])
    assert d[n]["cycles"] >= 20000, (n, d[n]["cycles"])
a, b = e["native"]["ride"]["lateral_rms_mps2"], e["fmu"]["ride"]["lateral_rms_mps2"]
assert abs(b - a) <= 0.02 * a, (a, b)
print(f"FIGURE fmu-loop: ride r.m.s. {b:.6f} m/s^2 on the FMU, {a:.6f} on the native plant "
      f"({100 * (b - a) / a:+.2f} %); {e['fmu']['commands_ok']} commands ok on each; "
      f"daemon cycles {d['fmu']['cycles']} and {d['native']['cycles']}")
PY
# One RigState per daemon cycle in each MCAP, none missed (and the r.m.s. bound once more).
"$PY" "$ROOT/tests/vcan/check_loop.py" "$RESULTS" native fmu 20000 1.02
