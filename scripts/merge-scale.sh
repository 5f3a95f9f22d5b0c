#!/usr/bin/env bash
# The merge's time and peak memory at 10⁴ and 10⁵ runs: shard folders filled with synthetic
# run files (rig/examples/synthetic_shards.rs; valid, sealed, the study's fingerprint), then
# `rig study merge` under /usr/bin/time. Prints one line per size; docs/study.md quotes them.
#
# Usage: scripts/merge-scale.sh [SHARDS]     (default 16 shards; needs about 2 GB of disk)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SHARDS=${1:-16}
cargo build --release -q -p rig --bin rig --example synthetic_shards
RIG=$ROOT/target/release/rig
W=$(mktemp -d /tmp/railrig-merge-scale.XXXXXX)
trap 'rm -rf "$W"' EXIT
for runs in 10000 100000; do
  seeds=$((runs / 10))
  cat > "$W/spec-$runs.toml" <<SPEC
config = "$ROOT/rig/config/default.toml"
actuator = "semi-active"
duration_s = 60
controllers = ["passive", "skyhook_on_off", "skyhook_continuous", "hinf", "nonfragile_hinf"]
tracks = ["low", "high"]
seeds = [$(seq -s, 1 "$seeds")]
speeds_kmh = [300]
SPEC
  "$ROOT/target/release/examples/synthetic_shards" "$W/spec-$runs.toml" "$SHARDS" "$W/$runs" > /dev/null
  /usr/bin/time -f '%e %M' -o "$W/time" "$RIG" study merge "$W/$runs"/shard-* --out "$W/$runs/merged" > /dev/null
  read -r wall rss_kb < "$W/time"
  files=$(find "$W/$runs/merged/runs" -name '*.json' | wc -l)
  du_mb=$(du -sm "$W/$runs/merged" | cut -f1)
  echo "merge of $runs runs from $SHARDS shards: $wall s wall, peak RSS $((rss_kb / 1024)) MB, $files run files ($du_mb MB) in one runs/ folder"
  rm -rf "${W:?}/$runs"
done
