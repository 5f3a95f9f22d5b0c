# Helpers for the cases: the loop cases' daemon config, waiting for readiness, reading summaries.
#
# The loop cases run rig/config/default.toml as checked in (its relative paths resolve from its
# own folder), with overrides given to `rig run` and `rig log` alike as --set (validated like the
# file; the logger records the config as the daemon ran it). Lockstep in a TCG VM: a few ms of
# silence between ticks is the VM, not a fault, so they raise the sensor timeout, the deadline
# (a whole period, the loosest the real-time clock allows: an overrun is a VM pause, not the
# loop) and the overrun budget.
LOOP_CONFIG=$ROOT/rig/config/default.toml
loop_config() { # loop_config CONTROLLER [TIMEOUT_CYCLES] [KEY=VALUE...]: sets the array SET, checks it
  local controller=$1 timeout=${2:-200}
  shift; if [ $# -gt 0 ]; then shift; fi
  SET=(--set "control.controller=$controller" --set "supervision.sensor_timeout_cycles=$timeout"
       --set supervision.overruns_per_100_to_failsafe=100 --set control.deadline_fraction=1)
  local kv
  for kv in "$@"; do SET+=(--set "$kv"); done
  "$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" --check
}
json_field() { # json_field FILE KEY[.KEY...]: one value of a --summary-json file
  "$PY" - "$@" <<'PY'
import json, sys
v = json.load(open(sys.argv[1]))
for k in sys.argv[2].split("."):
    v = v[k]
print(v)
PY
}
run_loop() { # run_loop NAME CONTROLLER IFACE SECONDS ACTUATOR [EMULATOR ARGS...]: emulator, rig run and
  # rig log on IFACE, lockstep, in a background subshell that cleans up after itself; ACTUATOR
  # semi-active or active; EMULATOR ARGS go to plant-emulator run (--fmu F --map M)
  trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
  # Simulated time: a VM the machine pauses is not a dead sensor.
  local extra=("bus.spec=socketcan:$3" "publish.service=railrig/$1" control.clock=lockstep)
  if [ "$5" = active ]; then
    extra+=(actuator.kind=active control.gains_yaw=../../gains/active/nonfragile_yaw.toml
            control.gains_lateral=../../gains/active/nonfragile_lateral.toml)
  fi
  loop_config "$2" 200 "${extra[@]}"
  RUST_LOG=warn "$RIG_BIN" log --out "$RESULTS/$1.mcap" --config "$LOOP_CONFIG" "${SET[@]}" 2> "$RESULTS/$1-log.txt" &
  local logger=$!
  logger_ready "$RESULTS/$1-log.txt"
  "$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" --summary-json "$RESULTS/$1-daemon.json" 2> "$RESULTS/$1-daemon.txt" &
  local daemon=$!
  daemon_ready "$RESULTS/$1-daemon.txt"
  "$PLANT_BIN" run --bus "socketcan:$3" --clock lockstep --duration "$4" --seed 5 --actuator "$5" \
    --vehicle "$ROOT/plant-emulator/vehicles/default.toml" --summary-json "$RESULTS/$1-emulator.json" "${@:6}" > "$RESULTS/$1-emulator.txt"
  kill -TERM "$daemon"; wait "$daemon"
  kill -INT "$logger"; wait "$logger"
  sed "s/^/FIGURE $1: /" "$RESULTS/$1-emulator.txt"
  sed "s/^/FIGURE $1 daemon: /" "$RESULTS/$1-daemon.txt" | grep -E "daemon: (cycles|latency|sensor frames)" || true
  sed "s/^/FIGURE $1 /" "$RESULTS/$1-log.txt" | grep "states written" || true
}
wait_for() { # wait_for SECONDS COMMAND...: polls every 0.2 s
  local n=$(( $1 * 5 )); shift
  while [ $n -gt 0 ]; do "$@" && return 0; sleep 0.2; n=$((n - 1)); done
  return 1
}
# Receivers say when they are ready; start the sender then, not after a guessed sleep.
said() { # said PATTERN FILE: FILE has a line matching PATTERN within 60 s, else its tail is shown
  wait_for 60 grep -q "$1" "$2" || { echo "not ready within 60 s; $2 says:"; tail -n 20 "$2"; return 1; }
}
logger_ready() { said "^rig log: subscribed" "$1"; }     # rig log has subscribed (start the daemon after this)
recorder_ready() { said "^rig record: recording" "$1"; } # rig record's socket is bound
daemon_ready() { said "rig run started" "$1"; }          # rig run has its bus open (RUST_LOG at info, the default)
injector_ready() { said "^rig inject: .* -> " "$1"; }    # rig inject has both buses open
# Tools without a ready line (candump): the kernel lists every CAN receive filter per interface
# in /proc/net/can/rcvlist_*; a new entry there means the new socket is bound.
can_receivers() { # can_receivers IFACE: the receive filters bound on IFACE
  cat /proc/net/can/rcvlist_* 2>/dev/null | awk -v d="$1" '$1 == d { n++ } END { print n + 0 }'
}
more_receivers() { [ "$(can_receivers "$1")" -gt "$2" ]; }
listener_ready() { # listener_ready IFACE BEFORE: more than BEFORE filters are bound on IFACE
  wait_for 60 more_receivers "$1" "$2" || { echo "no new receiver on $1 within 60 s"; return 1; }
}
# candump in the background, returned once its socket is bound; its pid in DUMP. A large
# receive buffer: candump in a TCG VM writing to the shared folder is slower than 3 kHz.
candump_start() { # candump_start OUT IFACE[,FILTER]...
  local out=$1; shift
  local iface=${1%%,*} before
  before=$(can_receivers "$iface")
  candump -r 8388608 -L "$@" > "$out" &
  DUMP=$!
  listener_ready "$iface" "$before"
}
candump_stop() { kill "$DUMP"; wait "$DUMP" 2>/dev/null || true; }
frames_sent() { # frames_sent FILE: frames the emulator sent, from its --summary-json FILE
  json_field "$1" frames_sent
}
stamped_after() { # stamped_after FILE T N: FILE (candump -L) has N frames stamped at or after T (s)
  [ "$(awk -v t="$2" '{ s = substr($1, 2, length($1) - 2); if (s + 0 >= t + 0) n++ } END { print n + 0 }' "$1")" -ge "$3" ]
}
has_lines() { [ "$(wc -l < "$1")" -ge "$2" ]; }
caught_up() { # caught_up SECONDS FILE N: FILE has N lines (a capture caught up with its sender)
  wait_for "$1" has_lines "$2" "$3"
}
