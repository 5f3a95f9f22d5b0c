#!/usr/bin/env bash
# A study on Slurm: one array task per shard, then the merge once all succeeded.
#
#   jid=$(sbatch --parsable --array=0-9 deploy/study/slurm.sbatch deploy/study/example.toml /scratch/study)
#   sbatch --dependency=afterok:$jid --wrap 'deploy/study/merge.sh /scratch/study'
#
# --array=0-(N-1) sets the shard count N (Slurm passes SLURM_ARRAY_TASK_COUNT); each task uses the
# CPUs it was given. Resubmitting after a failure reruns only the runs not written yet.
#SBATCH --job-name=railrig-study
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --output=railrig-study-%A_%a.log
set -euo pipefail
export JOBS=${SLURM_CPUS_PER_TASK:-0}
exec "${SLURM_SUBMIT_DIR:-.}/deploy/study/shard.sh" "$@"
