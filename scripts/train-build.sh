#!/usr/bin/env bash
# The train build measured: builds `rig` as deployed (--no-default-features --features train)
# and as on the workstation, checks that the train's dependency tree holds no study, report,
# plant emulator, fault injector, synthesis or solver code, and writes the tree and both
# stripped sizes into docs/architecture.md and the README between their `train-build` markers.
#
#   scripts/train-build.sh          # build, check, measure, rewrite the two sections
#   scripts/train-build.sh --check  # build and check only
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
check_only=false
[[ "${1:-}" == "--check" ]] && check_only=true

tree="$(cargo tree -p rig --no-default-features --features train -e normal --prefix depth)"
forbidden='^[0-9]+(plant-emulator|clarabel|rustfft|indicatif|pulldown-cmark|ratatui|zip|tokio-tungstenite|sdp|openblas)'
if grep -Eq "$forbidden" <<<"$tree"; then
  echo "train build: forbidden dependencies:" >&2
  grep -E "$forbidden" <<<"$tree" >&2
  exit 1
fi
# gains without its `synthesis` feature: loading and checking gain files, no LMI solver.
if cargo tree -p rig --no-default-features --features train -e features -i gains 2>/dev/null | grep -q 'gains feature "synthesis"'; then
  echo "train build: gains is built with its synthesis feature (the solver)" >&2
  exit 1
fi

size_of() { # the stripped size of a freshly built rig, MB
  local dir; dir="$(mktemp -d)"
  cp target/release/rig "$dir/rig"
  strip "$dir/rig"
  python3 -c 'import os,sys; print(f"{os.path.getsize(sys.argv[1]) / 1e6:.1f}")' "$dir/rig"
  rm -rf "$dir"
}
cargo build --release --quiet -p rig --no-default-features --features train
train_mb="$(size_of)"
cargo build --release --quiet -p rig
full_mb="$(size_of)"
echo "rig stripped: train build ${train_mb} MB, workstation build ${full_mb} MB"
$check_only && exit 0

today="$(date -u +%Y-%m-%d)"
direct="$(cargo tree -p rig --no-default-features --features train -e normal --depth 1 | sed -e '1d' -e "s#($ROOT/#(#")"
python3 - "$train_mb" "$full_mb" "$today" "$direct" <<'PY'
import pathlib, re, sys
train, full, today, direct = sys.argv[1:]
root = pathlib.Path.cwd()

def put(path, body):
    p = root / path
    s = p.read_text()
    new, n = re.subn(r"(<!-- train-build -->\n).*?(<!-- /train-build -->)", lambda m: m.group(1) + body + m.group(2), s, flags=re.S)
    if n != 1:
        sys.exit(f"{path}: no <!-- train-build --> section")
    p.write_text(new)

put("README.md", f"Stripped, the train binary is {train} MB against the workstation build's {full} MB\n"
                 f"(`scripts/train-build.sh`, {today}).\n")
put("docs/architecture.md", "```\n$ cargo tree -p rig --no-default-features --features train -e normal --depth 1\n"
                            f"rig\n{direct}\n```\n\nStripped: {train} MB (the workstation build: {full} MB), "
                            f"measured by `scripts/train-build.sh` on {today}.\n")
PY
