#!/usr/bin/env bash
# One shard of a study, as a cluster engine's task runs it: `rig study SPEC --shard I/N` into
# OUT_ROOT/shard-I. The index and the count come from the engine:
#   Slurm array job:          SLURM_ARRAY_TASK_ID, and SHARDS (else SLURM_ARRAY_TASK_COUNT)
#   Kubernetes Indexed Job:   JOB_COMPLETION_INDEX, and SHARDS from the manifest (kubernetes.yaml)
# A task that is restarted (preempted node, retried pod) skips the runs its folder already has.
# RIG names the binary (default: rig on PATH), JOBS the runs at a time (default: one per core).
# Then: deploy/study/merge.sh OUT_ROOT.
#
# Usage: deploy/study/shard.sh SPEC.toml OUT_ROOT
set -euo pipefail
spec=${1:?usage: shard.sh SPEC.toml OUT_ROOT}
root=${2:?usage: shard.sh SPEC.toml OUT_ROOT}
index=${SLURM_ARRAY_TASK_ID:-${JOB_COMPLETION_INDEX:-}}
# SHARDS first: Slurm's SLURM_ARRAY_TASK_COUNT is the size of the array submitted, so a shard
# resubmitted alone (`sbatch --array=3`) would see a count of 1.
count=${SHARDS:-${SLURM_ARRAY_TASK_COUNT:-}}
[ -n "$index" ] || { echo "shard.sh: no shard index (SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX)" >&2; exit 2; }
[ -n "$count" ] || { echo "shard.sh: no shard count (SHARDS or SLURM_ARRAY_TASK_COUNT)" >&2; exit 2; }
if [ "$index" -ge "$count" ]; then
  echo "shard.sh: shard index $index is not below the shard count $count: a part of an array resubmitted alone? submit with --export=ALL,SHARDS=N (N the study's shard count)" >&2
  exit 2
fi
echo "shard.sh: shard $index/$count of $spec into $root/shard-$index" >&2
exec "${RIG:-rig}" study "$spec" --out "$root/shard-$index" --shard "$index/$count" --jobs "${JOBS:-0}"
