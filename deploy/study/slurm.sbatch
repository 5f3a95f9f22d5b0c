#!/usr/bin/env bash
# A study on Slurm: one array task per shard, then the merge once all succeeded.
#
#   jid=$(sbatch --parsable --array=0-9 --export=ALL,SHARDS=10 deploy/study/slurm.sbatch deploy/study/example.toml /scratch/study)
#   sbatch --dependency=afterok:$jid --wrap 'deploy/study/merge.sh /scratch/study'
#
# Submit from the repository's folder (the task finds shard.sh under SLURM_SUBMIT_DIR); RIG in
# the exported environment names the binary if it is not on PATH. SHARDS is the study's shard
# count, fixed for the study: a task resubmitted alone (`--array=3`, after a cancel) must be given
# the same one. Each task uses the CPUs it was given. Resubmitting or requeueing a task reruns
# only the runs its folder does not have yet (tests/slurm/run.sh does all of this on a real
# slurmctld).
#SBATCH --job-name=railrig-study
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --output=railrig-study-%A_%a.log
set -euo pipefail
export JOBS=${SLURM_CPUS_PER_TASK:-0}
exec "${SLURM_SUBMIT_DIR:-.}/deploy/study/shard.sh" "$@"
