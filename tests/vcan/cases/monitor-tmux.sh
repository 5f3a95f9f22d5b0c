# `rig monitor` in a real terminal (tmux) on vcan0 while the emulator and the daemon run the loop
# (lockstep, so a slow VM changes the rates, not the verdicts): the screen lists every message
# of the semi-active schedule with a live rate, a clean E2E verdict and values in their physical
# range; `p` freezes the screen while frames go on; `/0x210` keeps EmulatorStatus only; `q` leaves
# with exit status 0. Screens are saved (monitor-screen.txt, .ansi with colours) for docs/.
set -euo pipefail
. "$ROOT/tests/vcan/lib.sh"
trap 'tmux kill-server 2>/dev/null || true; kill $(jobs -p) 2>/dev/null || true' EXIT
# tmux needs its socket on a local filesystem (the results folder is shared with the host).
TMUX_TMPDIR=$(mktemp -d /dev/shm/tmux.XXXXXX 2>/dev/null || mktemp -d /run/tmux.XXXXXX); export TMUX_TMPDIR
loop_config nonfragile_hinf 200 bus.spec=socketcan:vcan0 publish.enabled=false control.clock=lockstep
"$RIG_BIN" run --config "$LOOP_CONFIG" "${SET[@]}" 2> "$RESULTS/mon-daemon.txt" &
daemon_ready "$RESULTS/mon-daemon.txt"
"$PLANT_BIN" run --bus socketcan:vcan0 --clock lockstep --duration 60 --seed 4 \
  --vehicle "$ROOT/plant-emulator/vehicles/default.toml" > "$RESULTS/mon-emulator.txt" 2>&1 &

# The monitor in a 200 x 50 terminal; its exit status lands in monitor.rc.
tmux new-session -d -s mon -x 200 -y 50 \
  "$RIG_BIN monitor --bus socketcan:vcan0 2> $RESULTS/monitor-stderr.txt; echo \$? > $RESULTS/monitor.rc; sleep 30"
shot() { tmux capture-pane -p -t mon > "$RESULTS/$1.txt"; }
CHECK="$PY $ROOT/tests/vcan/check_monitor_screen.py"
all_live() { shot screen-wait; $CHECK live "$RESULTS/screen-wait.txt" > /dev/null 2>&1; }
# By the clock, not by a count of polls: one check is a Python start, seconds in a slow VM.
deadline=$((SECONDS + 180))
until all_live; do
  [ $SECONDS -lt $deadline ] || { echo "the screen did not show every message live within 180 s:"; cat "$RESULTS/screen-wait.txt" "$RESULTS/monitor-stderr.txt"; exit 1; }
  sleep 1
done
sleep 2
shot monitor-screen
tmux capture-pane -p -e -t mon > "$RESULTS/monitor-screen.ansi"
$CHECK live "$RESULTS/monitor-screen.txt" | sed 's/^/FIGURE /'

# Pause: two screens 1.5 s apart are the same, and say PAUSED; after `p` again the count moves on.
tmux send-keys -t mon p; sleep 1; shot paused-1; sleep 1.5; shot paused-2
$CHECK paused "$RESULTS/paused-1.txt" "$RESULTS/paused-2.txt" | sed 's/^/FIGURE /'
tmux send-keys -t mon p; sleep 1.5; shot resumed
$CHECK resumed "$RESULTS/paused-2.txt" "$RESULTS/resumed.txt" | sed 's/^/FIGURE /'

# Filter by ID: EmulatorStatus only; Esc brings every row back.
tmux send-keys -t mon / 0 x 2 1 0 Enter; sleep 1; shot filtered
$CHECK filtered "$RESULTS/filtered.txt" EmulatorStatus | sed 's/^/FIGURE /'
tmux send-keys -t mon Escape; sleep 1; shot unfiltered
$CHECK live "$RESULTS/unfiltered.txt" > /dev/null

tmux send-keys -t mon q
wait_for 20 test -s "$RESULTS/monitor.rc" || { echo "rig monitor did not quit on q"; shot stuck; cat "$RESULTS/stuck.txt"; exit 1; }
rc=$(cat "$RESULTS/monitor.rc")
[ "$rc" = 0 ] || { echo "rig monitor exited $rc:"; cat "$RESULTS/monitor-stderr.txt"; exit 1; }
echo "FIGURE q: rig monitor exited 0"
