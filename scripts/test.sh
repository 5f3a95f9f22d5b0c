#!/usr/bin/env bash
# The whole railrig test suite, from a fresh Debian machine: installs what it needs, then runs
# formatting and lint checks, the Rust tests, and the cross-checks against tools nobody here
# wrote (cantools, crcmod, python-can, CVXPY with Clarabel and SCS) in a pinned virtual environment of its own (.venv-test),
# the vcan suite on a real kernel CAN stack (inside a VM where this kernel has no CAN), and the
# README's deployment steps under systemd in a VM (tests/deploy), and a bounded libFuzzer run of
# every fuzz target (fuzz/).
# Prints the time each part took. Exit status is non-zero if any part fails.
#
# scripts/test.sh --under-load runs all of it with `stress-ng --cpu 2` (Debian's package) busy
# beside it from start to end: the verdicts must not depend on how busy the machine is.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
. "$ROOT/scripts/apt.sh"
UNDER_LOAD=
if [ "${1:-}" = --under-load ]; then UNDER_LOAD=1; fi

# A fresh clone's run writes its builds into this folder (target/, fuzz/target, the VM images
# under .cache/, .venv-test): builds shared by every part, not one per part. No incremental
# state: nothing here is rebuilt after an edit, and it was 1.8 GB of target/.
export CARGO_INCREMENTAL=0
NEED_GB=${RAILRIG_TEST_DISK_GB:-8}
free_gb() { df -Pk "$ROOT" | awk 'NR == 2 {printf "%.1f", $4 / 1048576}'; }
FREE_AT_START=$(free_gb)
echo "disk: $FREE_AT_START GB free under $ROOT at the start; a fresh clone's run writes about $NEED_GB GB"
if awk -v f="$FREE_AT_START" -v n="$NEED_GB" 'BEGIN {exit !(f < n)}'; then
  echo "warning: less than $NEED_GB GB free: the run may stop with 'No space left on device'"
fi

declare -a TIMES=()
part() { # part NAME COMMAND...
  local name=$1; shift
  local t0=$SECONDS
  echo
  echo "==> $name"
  "$@"
  TIMES+=("$(printf '%-32s %5ds' "$name" $((SECONDS - t0)))")
}

summary() {
  [ -z "${STRESS_PID:-}" ] || kill "$STRESS_PID" 2>/dev/null || true
  echo
  echo "==> time per part${UNDER_LOAD:+ (under load: stress-ng --cpu 2 beside it)}"
  printf '  %s\n' "${TIMES[@]}"
  echo "disk: $(free_gb) GB free at the end"
}
trap summary EXIT
if [ -n "$UNDER_LOAD" ]; then
  command -v stress-ng >/dev/null 2>&1 || { apt_get update -qq && apt_get install -y -qq stress-ng >/dev/null; }
  stress-ng --cpu 2 --quiet > /dev/null 2>&1 &
  STRESS_PID=$!
  echo "under load: stress-ng --cpu 2 (pid $STRESS_PID) for the whole run"
fi

need_cmd() { command -v "$1" >/dev/null 2>&1; }

python_env() {
  local venv=$ROOT/.venv-test req=$ROOT/tests/interop/requirements.txt
  local stamp=$venv/.requirements.sha256
  local want; want=$(sha256sum "$req" | cut -d' ' -f1)
  if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    if ! python3 -m venv --help >/dev/null 2>&1; then
      apt_get update -qq && apt_get install -y -qq python3-venv
    fi
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$req"
    echo "$want" > "$stamp"
  fi
  "$venv/bin/python" -c 'import cantools, can, crcmod; print("cantools", cantools.__version__, "python-can", can.__version__)'
}

system_packages() {
  # clarabel's SDP cones link Debian's OpenBLAS (see gains/Cargo.toml).
  # chromium: the interop test opens report.html in it (tests/interop/test_report_html.py).
  local missing=()
  for p in libopenblas-dev libgfortran-12-dev pkg-config chromium; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "installing ${missing[*]}"
    apt_get update -qq && apt_get install -y -qq "${missing[@]}" >/dev/null
  fi
  echo "system packages present"
}

toolchain() {
  need_cmd cargo || { echo "cargo not found: install Rust 1.95 (rustup)"; exit 1; }
  cargo --version
  rustup component add clippy rustfmt >/dev/null 2>&1 || true
}

fuzz_all() {
  # cargo-fuzz from crates.io, pinned; the fuzz targets build on nightly or, without one, on
  # stable with RUSTC_BOOTSTRAP (scripts/fuzz.sh). A bounded run per target: crashes fail CI,
  # the 10-minute campaigns are run by hand (`scripts/fuzz.sh 600`, docs/fuzzing.md).
  need_cmd cargo-fuzz || cargo install cargo-fuzz --version 0.13.2 --locked --quiet
  cargo fuzz --version
  scripts/fuzz.sh "${FUZZ_SECONDS:-20}"
}

interop() {
  "$ROOT/.venv-test/bin/pytest" -q tests/interop
}

part "system packages" system_packages
part "toolchain" toolchain
part "python cross-check tools" python_env
part "cargo fmt --check" cargo fmt --all -- --check
part "cargo clippy -D warnings" cargo clippy --workspace --all-targets --quiet -- -D warnings
# Sibling modules that use each other can be neither read nor moved alone.
part "no import cycles between modules" python3 scripts/module-cycles.py
# A function a reader cannot hold at once is split where it wants a name.
part "no function over 100 lines" python3 scripts/long-functions.py
part "cargo test (workspace)" cargo test --workspace
# The soak, the long closed-loop studies and the slowest design, #[ignore]d so that `cargo test`
# stays quick (the other ignored tests need a vcan interface: the vcan suite runs them).
# One --workspace invocation: `-p CRATE` would build that crate and its dependencies again with
# its features alone (three more builds, a gigabyte more of target/, minutes).
long_tests() {
  cargo test --workspace --no-fail-fast --test log_mcap --test daemon_loop --test closed_loop --test study \
    --test comfort --test integrator -- --ignored
}
part "cargo test (soak, long loops)" long_tests
part "interop (cantools, python-can)" interop
part "fuzz (libFuzzer, every target)" fuzz_all
part "vcan suite (kernel CAN, VM)" tests/vcan/run.sh
part "deployment (systemd, VM)" tests/deploy/run.sh
part "Slurm cluster (array job, faults)" tests/slurm/run.sh
# The README's examples from another folder, each with the exit code the README gives it (after
# the Slurm case, whose release build they reuse).
part "README examples from /tmp" scripts/readme-examples.sh
