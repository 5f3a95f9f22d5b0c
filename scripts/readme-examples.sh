#!/usr/bin/env bash
# The README's example commands, run as a user in another folder would: from a fresh directory
# under /tmp, with the repository's path given (`--manifest-path`, and the files by their paths
# in it), each with the exit code the README states for it. The deployment block is the
# deployment test's (tests/deploy), and `scripts/test.sh` is the command running this.
set -uo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d /tmp/railrig-readme.XXXXXX)
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1
cargo build --manifest-path "$ROOT/Cargo.toml" --release -q -p rig || exit 1
failed=0
# example EXPECTED_EXIT WHAT ARGS...: one `rig` command of the README, its exit code checked.
example() {
  local want=$1 what=$2
  shift 2
  cargo run --manifest-path "$ROOT/Cargo.toml" --release -q -p rig -- "$@" > out.log 2>&1
  local got=$?
  if [ "$got" = "$want" ]; then
    echo "ok    exit $got: $what"
  else
    echo "FAIL  exit $got, README says $want: $what: rig $*"
    tail -5 out.log
    failed=1
  fi
}
cfg="$ROOT/rig/config/default.toml"
example 0 "the main job (the ride-comfort study)" sim --config "$cfg" --out sim-out
[ -f sim-out/report.json ] || { echo "FAIL  the main job wrote no sim-out/report.json"; failed=1; }
example 0 "--speed 350: hunting below EN 14363's limits, a flange-contact warning" \
  sim --config "$cfg" --speed 350 --duration 20 --out sim-350
grep -q "WARNING, sustained flange contact" out.log || { echo "FAIL  no flange-contact warning at 350 km/h"; failed=1; }
example 3 "worn wheels: unstable running by EN 14363, report written" \
  sim --config "$cfg" --vehicle "$ROOT/plant-emulator/vehicles/worn-wheels.toml" --duration 20 --out sim-worn
[ -f sim-worn/report.json ] || { echo "FAIL  the unstable run wrote no report"; failed=1; }
example 0 "the config check the README's deployment runs" run --config "$cfg" --check
example 0 "the bus load of the README's bus table" busload
# The README names these commands: the list above is the README's.
for cmd in "cargo run --release -p rig -- sim" "--speed 350" "worn-wheels.toml" "rig busload" "--check"; do
  grep -qF -- "$cmd" "$ROOT/README.md" || { echo "FAIL  README no longer names: $cmd (update this script)"; failed=1; }
done
exit "$failed"
