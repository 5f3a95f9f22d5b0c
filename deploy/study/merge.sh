#!/usr/bin/env bash
# The merge step after every shard of a study finished: OUT_ROOT/shard-* into OUT_ROOT/merged
# (study.md, study.json, study_sperling.svg, every run file) — the same bytes an unsharded
# `rig study` writes. Fails, naming the runs, if a shard is missing or incomplete.
#
# Usage: deploy/study/merge.sh OUT_ROOT
set -euo pipefail
root=${1:?usage: merge.sh OUT_ROOT}
shopt -s nullglob
shards=("$root"/shard-*)
[ ${#shards[@]} -gt 0 ] || { echo "merge.sh: no $root/shard-* folders" >&2; exit 2; }
exec "${RIG:-rig}" study merge "${shards[@]}" --out "$root/merged"
