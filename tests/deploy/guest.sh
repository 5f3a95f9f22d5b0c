#!/usr/bin/env bash
# Inside the deployment VM, run by deploy-test.service after multi-user.target on every boot.
# Boot 1: the README's CAN (bench) and install blocks, as written, then a reboot. Boot 2: what
# a train switched on must show, each from systemd's own tools, then power off. Lines starting
# FIGURE are the figures the host prints; deploy.rc is the verdict.
set -uo pipefail
R=/mnt/results
STAGE=/var/lib/deploy-test/stage
exec >> "$R/guest.log" 2>&1
mkdir -p /var/lib/deploy-test
stage=$(cat "$STAGE" 2>/dev/null || echo 1)
echo "=== boot $stage, $(date -u +%T)"
finish() { echo "$1" > "$R/deploy.rc"; sync; systemctl poweroff --no-block; exit 0; }
fail() { echo "FAILED: $*"; journalctl -b --no-pager -u rig -u rig-log -u systemd-networkd | tail -n 60; finish 1; }
figure() { echo "FIGURE $*"; }
prop() { systemctl show "$1" -p "$2" --value; }
is_active_rig() { [ "$(systemctl is-active rig)" = active ] && [ "$(prop rig MainPID)" != 0 ]; }
wait_for() { # wait_for SECONDS COMMAND...: by the clock (a check can take a second in the VM)
  local end=$((SECONDS + $1)); shift
  while [ $SECONDS -lt $end ]; do "$@" && return 0; sleep 0.2; done
  "$@"
}

if [ "$stage" = 1 ]; then
  cd /mnt/repo || fail "no repository"
  echo "--- README: CAN interface (bench)"; cat "$R/can.sh"
  bash -euxo pipefail "$R/can.sh" || fail "the README's CAN block"
  wait_for 30 ip link show can0 up >/dev/null 2>&1 ||
    { ip -d link show can0; fail "can0 did not come up"; }
  ip -d link show can0 | sed -n 1,3p
  echo "--- README: install"; cat "$R/install.sh"
  bash -euxo pipefail "$R/install.sh" || fail "the README's install block"
  [ "$(systemctl is-active rig)" = active ] || fail "rig is $(systemctl is-active rig) after enable --now"
  # The one thing the VM adds: it is a TCG emulation, ~10x slower than the computer it stands
  # for, so a drop-in widens the deadline and the sensor timeout as the vcan suite does
  # (tests/vcan/lib.sh). It uses the daemon's own --set; the installed files stay as installed.
  mkdir -p /etc/systemd/system/rig.service.d
  cp /mnt/repo/tests/deploy/50-vm-timing.conf /etc/systemd/system/rig.service.d/
  systemctl daemon-reload
  figure "VM drop-in: WatchdogSec=$(sed -n 's/^WatchdogSec=//p' /etc/systemd/system/rig.service.d/50-vm-timing.conf) s,$(grep '^ExecStart=/' /etc/systemd/system/rig.service.d/50-vm-timing.conf | sed 's/.*rig.toml//')"
  figure "boot 1: README steps done, rig $(systemctl is-active rig), rig-log $(systemctl is-active rig-log)"
  echo 2 > "$STAGE"; sync
  systemctl reboot --no-block
  exit 0
fi

# --- boot 2: switched on ---------------------------------------------------------------------
# A progress log every 5 s (jobs, the units, the busiest processes), so a hang can be read after.
( while :; do
    { echo "--- $(date -u +%T)"; systemctl list-jobs --no-pager; systemctl status rig rig-log --no-pager -n 3
      top -b -n 1 | sed -n 7,14p; } >> "$R/progress.log" 2>&1
    sleep 5
  done ) &
# The whole boot has 10 minutes; then it fails with what it has.
( sleep 600; echo "FAILED: boot 2 did not finish within 600 s"; finish 124 ) &
[ "$(systemctl is-enabled rig)" = enabled ] || fail "rig is not enabled"
[ "$(systemctl is-active rig)" = active ] || fail "rig is $(systemctl is-active rig) after the reboot"
[ "$(prop rig SubState)" = running ] || fail "rig SubState $(prop rig SubState)"
boot_us=$(prop rig ActiveEnterTimestampMonotonic)
start_us=$(prop rig InactiveExitTimestampMonotonic)
main_us=$(prop rig ExecMainStartTimestampMonotonic)
figure "after reboot: rig.service active (running), READY $(( (boot_us - start_us) / 1000 )) ms after its start (--check included; $(( (boot_us - main_us) / 1000 )) ms after ExecStart), $(( boot_us / 1000 )) ms after the kernel started; NRestarts $(prop rig NRestarts)"
journalctl -b -u rig --no-pager -o cat | grep -q "^Started rig.service\|Started railrig" || fail "no 'Started' (READY) in the journal"
# The unit says 2 s; the VM's drop-in 10 s (50-vm-timing.conf).
[ "$(prop rig WatchdogUSec)" = 10s ] || fail "WatchdogUSec $(prop rig WatchdogUSec)"
figure "systemctl show: WatchdogUSec=$(prop rig WatchdogUSec) StatusText='$(prop rig StatusText)' Type=$(prop rig Type)"
# Watchdog pings while the bus is silent (no emulator yet): the last ping time moves on.
w1=$(prop rig WatchdogTimestampMonotonic); sleep 1.5; w2=$(prop rig WatchdogTimestampMonotonic)
[ -n "$w1" ] && [ "$w2" -gt "$w1" ] || fail "no watchdog ping while the bus is silent ($w1 -> $w2)"
figure "watchdog pinged while the bus was silent: last ping moved $(( (w2 - w1) / 1000 )) ms in 1.5 s"
pid=$(prop rig MainPID)
policy=$(chrt -p "$pid" | sed -n 's/.*policy: //p')
[ "$policy" = SCHED_FIFO ] || fail "the daemon runs $policy, not SCHED_FIFO: the unit's capabilities did not take"
figure "the daemon under the unit: $policy priority $(chrt -p "$pid" | sed -n 's/.*priority: //p'), $(grep VmLck /proc/$pid/status | tr -s '\t ' ' ') locked (mlockall)"
[ "$(systemctl is-active rig-log)" = active ] || fail "rig-log is $(systemctl is-active rig-log)"
ps -o user=,comm= -p "$pid" -p "$(prop rig-log MainPID)" | sed 's/^/  process: /'

# The vehicle on can0: the daemon goes Active and candump sees its commands.
EMU=$(cat "$R/emulator-path")
candump -r 8388608 -L can0,110:7FF > "$R/commands.log" &
dump=$!
sleep 1
"$EMU" run --bus socketcan:can0 --clock realtime --duration 40 --seed 4 \
  --vehicle /mnt/repo/plant-emulator/vehicles/default.toml > "$R/emulator.txt" 2> "$R/emulator-err.txt" &
emu=$!
active() { journalctl -b -u rig --no-pager -o cat | grep -q 'to="Active"'; }
wait_for 30 active || fail "the daemon did not go Active with the emulator on can0"
figure "daemon went Active with the emulator on can0: $(journalctl -b -u rig --no-pager -o cat | grep -m1 'to="Active"' | cut -c1-120)"
sleep 4
# systemctl stop: the last command on the bus is the fail-safe one (of a running daemon).
wait_for 60 is_active_rig || fail "rig is not active before the stop"
t_stop=$(date +%s.%N)
timeout 60 systemctl stop rig || fail "systemctl stop rig did not return within 60 s"
t_stopped=$(date +%s.%N)
echo "$t_stop $t_stopped" > "$R/stop-times"
figure "systemctl stop rig took $(awk -v a="$t_stop" -v b="$t_stopped" 'BEGIN {printf "%.0f", (b - a) * 1000}') ms"
sleep 1
kill "$dump"; wait "$dump" 2>/dev/null
# Watchdog: a stopped loop (SIGSTOP) is killed and restarted by systemd.
timeout 120 systemctl start rig || fail "rig did not start again within 120 s"
wait_for 30 active || true
# The SIGSTOP must reach a running daemon: on a loaded host the VM can stall the daemon past its
# watchdog on its own, and then the pid read a moment ago is gone; take the new one and retry.
stopped=""
for attempt in 1 2 3; do
  wait_for 60 is_active_rig || fail "rig is not active before the SIGSTOP"
  old=$(prop rig MainPID)
  restarts=$(prop rig NRestarts)
  t0=$(date +%s%N)
  logger -t deploy-test "SIGSTOP to the daemon, pid $old (attempt $attempt)"
  if kill -STOP "$old" 2>/dev/null; then stopped=$old; break; fi
  echo "attempt $attempt: pid $old was gone before the SIGSTOP (restarts so far $restarts)"
done
[ -n "$stopped" ] || fail "could not SIGSTOP a running daemon in 3 attempts"
restarted() { local p; p=$(prop rig MainPID); [ "$p" != 0 ] && [ "$p" != "$old" ] && [ "$(systemctl is-active rig)" = active ]; }
wait_for 60 restarted || fail "systemd did not restart the stopped daemon within 60 s"
t1=$(date +%s%N)
figure "kill -STOP of the daemon: restarted by the watchdog in $(( (t1 - t0) / 1000000 )) ms (WatchdogSec 10 s in the VM + RestartSec 1 s + start), NRestarts $restarts -> $(prop rig NRestarts), result '$(journalctl -b -u rig --no-pager -o cat | grep -i 'watchdog' | tail -n 1 | cut -c1-100)'"
wait "$emu" || true
cp "$R/emulator.txt" "$R/emulator-summary.txt"
sed 's/^/FIGURE emulator: /' "$R/emulator.txt" | grep -E "fail-safe|timeout|frames" || true
# The logger: stopped, its files finished; copied out for the host's mcap reader.
systemctl stop rig-log
mkdir -p "$R/log"
cp /var/lib/railrig/log/* "$R/log/" 2>/dev/null
figure "rig-log files: $(ls /var/lib/railrig/log | tr '\n' ' ')($(du -sb /var/lib/railrig/log | cut -f1) bytes)"
journalctl -b -u rig-log --no-pager -o cat | tail -n 3 | sed 's/^/  rig-log: /'
systemd-analyze security rig.service --no-pager > "$R/security-rig.txt" 2>&1
systemd-analyze security rig-log.service --no-pager > "$R/security-rig-log.txt" 2>&1
figure "systemd-analyze security: rig.service $(grep -o 'Overall exposure level.*' "$R/security-rig.txt" | sed 's/.*: //'), rig-log.service $(grep -o 'Overall exposure level.*' "$R/security-rig-log.txt" | sed 's/.*: //')"
# The unit's journal and the test's markers, in one time order (monotonic stamps, fixed width).
{ journalctl -b -u rig --no-pager -o short-monotonic; journalctl -b -t deploy-test --no-pager -o short-monotonic; } |
  grep '^\[' | sort -s > "$R/journal-rig.txt"
finish 0
