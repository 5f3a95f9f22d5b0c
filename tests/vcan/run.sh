#!/usr/bin/env bash
# The vcan integration suite: every case in tests/vcan/cases/ runs against a real kernel CAN
# stack. Natively where this kernel has vcan (a developer laptop, a CI runner with the module);
# otherwise inside a small VM (virtme-ng + QEMU, TCG) that boots Debian's kernel, which has the CAN
# modules, over the host's own filesystem, so host-built binaries run unchanged inside.
#
# The guest's exit status does not reach the host, so each case writes its exit code and output
# into a results folder shared read-write with the VM; this script reads them after the VM exits
# and fails if any case failed or did not report. Downloads are cached in .cache/vcan.
#
# Usage: tests/vcan/run.sh [--under-load] [CASE...]        (default: every case)
#
# --under-load runs `stress-ng --cpu 2` (Debian's package) beside the whole run, building
# included: the suite's verdicts must not depend on how busy the machine is.
set -euo pipefail
UNDER_LOAD=
if [ "${1:-}" = --under-load ]; then UNDER_LOAD=1; shift; fi
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
CACHE=$ROOT/.cache/vcan
CASES_DIR=$ROOT/tests/vcan/cases
mkdir -p "$CACHE"
. "$ROOT/scripts/apt.sh"
. "$ROOT/tests/vcan/kernel.sh"

if [ $# -gt 0 ]; then CASES=("$@"); else
  CASES=(); for f in "$CASES_DIR"/*.sh; do CASES+=("$(basename "$f" .sh)"); done
fi

log() { echo "[vcan] $*"; }

native_vcan() {
  # True if this kernel can create a vcan interface here (needs root and the vcan module).
  modprobe vcan 2>/dev/null || true
  if ip link add dev rrprobe0 type vcan 2>/dev/null; then ip link del rrprobe0; return 0; fi
  return 1
}

apt_ensure() { # apt_ensure CMD PACKAGE...
  local cmd=$1; shift
  command -v "$cmd" >/dev/null 2>&1 && return 0
  log "installing $*"
  if [ -z "${APT_UPDATED:-}" ]; then apt_get update -qq; APT_UPDATED=1; fi
  apt_get install -y -qq "$@" >/dev/null
}

setup_vm() {
  apt_ensure qemu-system-x86_64 qemu-system-x86
  apt_ensure modprobe kmod
  apt_ensure busybox busybox-static
  fetch_kernel
  if [ ! -f "/lib/modules/$KVER/modules.dep" ]; then
    mkdir -p /lib/modules
    rm -rf "/lib/modules/$KVER"
    cp -a "$KROOT/lib/modules/$KVER" /lib/modules/
    depmod "$KVER"
  fi
  if [ ! -x "$CACHE/vng/bin/vng" ]; then
    log "installing virtme-ng"
    python3 -m venv "$CACHE/vng"
    "$CACHE/vng/bin/pip" install --quiet --disable-pip-version-check virtme-ng==1.42
  fi
}

stop_load() { [ -z "${STRESS_PID:-}" ] || kill "$STRESS_PID" 2>/dev/null || true; }
if [ -n "$UNDER_LOAD" ]; then
  apt_ensure stress-ng stress-ng
  stress-ng --cpu 2 --quiet > /dev/null 2>&1 &
  STRESS_PID=$!
  trap stop_load EXIT
  log "under load: stress-ng --cpu 2 (pid $STRESS_PID) for the whole run"
fi

# --- host-built binaries the cases use -------------------------------------------------------
apt_ensure candump can-utils
apt_ensure tmux tmux
log "building"
# The binaries as `cargo test --workspace` builds them (uplifted to target/debug/): after the
# test run this is a no-op. `cargo build` would unify features without the dev-dependencies and
# `-p CRATE` with that crate's alone: each is another build of the shared dependencies.
# One cargo run: the JSON messages name the transport test's executable.
TRANSPORT_TEST_BIN=$(cargo test --quiet --workspace --no-run --message-format=json |
  python3 -c 'import json,sys
for l in sys.stdin:
    m=json.loads(l)
    t=m.get("target") or {}
    if m.get("reason")=="compiler-artifact" and m.get("executable") and t.get("name")=="transport_socketcan" and "test" in t.get("kind",[]):
        print(m["executable"])' | tail -n 1)
[ -x "$TRANSPORT_TEST_BIN" ] || { log "transport test binary not found"; exit 1; }
# The vehicle FMU's binary (a cdylib, which test builds do not make), beside plant-emulator.
cargo build --quiet -p vehicle-fmu

RESULTS=$(mktemp -d /tmp/railrig-vcan.XXXXXX)
# VCAN_KEEP=1 keeps the results folder (logs, MCAPs, configs) for a look afterwards.
if [ -n "${VCAN_KEEP:-}" ]; then trap 'stop_load; echo "[vcan] results kept in $RESULTS"' EXIT; else trap 'stop_load; rm -rf "$RESULTS"' EXIT; fi
cat > "$RESULTS/env.sh" <<ENV
export ROOT='$ROOT'
export RESULTS='$RESULTS'
export RIG_BIN='$ROOT/target/debug/rig'
export PLANT_BIN='$ROOT/target/debug/plant-emulator'
export TRANSPORT_TEST_BIN='$TRANSPORT_TEST_BIN'
export PY='$ROOT/.venv-test/bin/python'
export PATH='$PATH'
export CASES='${CASES[*]}'
ENV

t0=$SECONDS
if native_vcan; then
  log "native vcan available: running on this kernel"
  bash "$ROOT/tests/vcan/guest.sh" "$RESULTS" || true
else
  setup_vm
  log "no vcan on this kernel: booting $KVER under QEMU (TCG)"
  # An hour at most: the suite takes 11 min on an idle 2-core machine, 30 under stress-ng.
  PATH=$CACHE/vng/bin:$PATH timeout "${VCAN_VM_TIMEOUT:-3600}" vng --run "$VMLINUZ" --disable-kvm --memory 2G --cpus 2 \
    --rwdir "$RESULTS" --exec "bash $ROOT/tests/vcan/guest.sh $RESULTS" > "$RESULTS/vm-console.log" 2>&1 || true
fi
log "cases finished in $((SECONDS - t0)) s"

passed=0; failed=0
for c in "${CASES[@]}"; do
  if [ ! -f "$RESULTS/$c.rc" ]; then
    echo "FAIL $c (no result: the case did not run or the VM died)"; failed=$((failed + 1))
    [ -f "$RESULTS/vm-console.log" ] && tail -n 40 "$RESULTS/vm-console.log"
    continue
  fi
  rc=$(cat "$RESULTS/$c.rc")
  secs=$(cat "$RESULTS/$c.secs" 2>/dev/null || echo "?")
  if [ "$rc" = 0 ]; then
    echo "PASS $c (${secs} s)"; passed=$((passed + 1))
    grep -h '^FIGURE ' "$RESULTS/$c.log" 2>/dev/null | sed 's/^FIGURE /     /' || true
  else
    echo "FAIL $c (exit $rc, ${secs} s); its output:"; failed=$((failed + 1))
    sed 's/^/    | /' "$RESULTS/$c.log" | tail -n 80
  fi
done
# The loggers' MCAP files against their channels' schemas (JSON Schema; ros2msg by the official
# decoder and encoder, byte for byte), here on the host: in the emulated guest it took minutes.
present=()
for f in passive.mcap nonfragile.mcap active-passive.mcap active-nonfragile.mcap th.mcap; do
  if [ -f "$RESULTS/$f" ]; then present+=("$f"); fi
done
if [ ${#present[@]} -gt 0 ]; then
  if out=$("$ROOT/.venv-test/bin/python" "$ROOT/tests/vcan/check_schemas.py" "$RESULTS" "${present[@]}" 2>&1); then
    echo "PASS schema of every logged message"; echo "$out" | sed 's/^/     /'
  else
    echo "FAIL schema of the logged messages:"; echo "$out" | sed 's/^/    | /' | tail -n 20; failed=$((failed + 1))
  fi
fi
# The monitor's screen as a picture (docs/monitor.png is one), where Chromium is installed.
if [ -f "$RESULTS/monitor-screen.ansi" ] && command -v chromium > /dev/null; then
  python3 "$ROOT/scripts/ansi_screenshot.py" "$RESULTS/monitor-screen.ansi" "$RESULTS/monitor.png" 200 50 | sed 's/^/     monitor screenshot: /' || true
fi
echo "vcan: $passed passed, $failed failed"
[ "$failed" = 0 ]
