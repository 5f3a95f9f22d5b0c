# railrig's vehicle exported as an FMU and played back by plant-emulator on a real kernel CAN
# bus, lockstep, against rig run and rig log: the same 20 s run (seed, track, nonfragile H-inf)
# on the native plant (vcan0) and on the FMU (vcan1). Lockstep makes both runs deterministic,
# so the emulators' ride figures and the daemons' cycle counts must be equal, not close (a 30 s
# lockstep wait: a missed command in a paused VM would make the runs differ for no fault of theirs).
set -euo pipefail
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
. "$ROOT/tests/vcan/lib.sh"
# The daemons start before their plants; the FMU plant takes longer to start in the VM (the
# archive extracted, the track generated inside the FMU) than the usual 200-cycle sensor
# timeout, and a timeout cycle before the first frame would set the runs apart. 10 s on both.
export LOOP_TIMEOUT_CYCLES=10000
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
for k in ("ticks", "commands_ok", "commands_rejected", "failsafe_ticks"):
    assert e["native"][k] == e["fmu"][k], (k, e["native"][k], e["fmu"][k])
assert e["fmu"]["ticks"] == 20000 and e["fmu"]["commands_rejected"] == 0, e["fmu"]
assert e["native"]["ride"] == e["fmu"]["ride"], (e["native"]["ride"], e["fmu"]["ride"])
assert d["native"]["cycles"] == d["fmu"]["cycles"], (d["native"]["cycles"], d["fmu"]["cycles"])
print(f"FIGURE fmu-loop: ride r.m.s. {e['fmu']['ride']['lateral_rms_mps2']:.6f} m/s^2 on both plants, "
      f"{e['fmu']['commands_ok']} commands ok, {d['fmu']['cycles']} daemon cycles each")
PY
