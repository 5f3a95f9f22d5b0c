#!/usr/bin/env bash
# One shard of a study, as a cluster engine's task runs it: `rig study SPEC --shard I/N` into
# OUT_ROOT/shard-I. The index and the count come from the engine:
#   Slurm array job:          SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT  (slurm.sbatch)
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
count=${SLURM_ARRAY_TASK_COUNT:-${SHARDS:-}}
[ -n "$index" ] || { echo "shard.sh: no shard index (SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX)" >&2; exit 2; }
[ -n "$count" ] || { echo "shard.sh: no shard count (SLURM_ARRAY_TASK_COUNT or SHARDS)" >&2; exit 2; }
exec "${RIG:-rig}" study "$spec" --out "$root/shard-$index" --shard "$index/$count" --jobs "${JOBS:-0}"
