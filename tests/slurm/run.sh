#!/usr/bin/env bash
# A study on a real Slurm cluster of one node (this machine, its real cores): Debian's slurmctld,
# slurmd and munge started here in the foreground, `deploy/study/slurm.sbatch` submitted as
# docs/study-at-scale.md tells a user, and the faults a cluster brings:
#
#   - one array task cancelled mid-run (scancel) and resubmitted alone;
#   - one task's rig killed with SIGKILL inside its step, the task requeued (scontrol requeue);
#   - the node drained while tasks wait, then resumed;
#
# after which `rig study merge` of the shard folders must equal, byte for byte, `rig study` of
# the same spec on one machine, with every run once; and a shard's run file truncated on disk
# must be refused by the merge with its name. Needs root (the daemons, apt).
#
# Usage: tests/slurm/run.sh          (scripts/test.sh runs it)
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
. "$ROOT/scripts/apt.sh"

say() { echo "slurm: $*"; }
fail() { echo "slurm: FAIL: $*" >&2; exit 1; }

missing=()
for p in slurmctld slurmd slurm-client munge; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing ${missing[*]}"
  apt_get update -qq && apt_get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
cargo build --release -q -p rig
RIG=$ROOT/target/release/rig

W=$(mktemp -d /tmp/railrig-slurm.XXXXXX)
PIDS=()
stop_all() {
  local p
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null || true; done
}
on_exit() {
  local rc=$?
  stop_all
  if [ $rc -ne 0 ]; then
    for f in "$W"/munged.out "$W"/slurmctld.log "$W"/slurmd.log "$W"/logs/*.log; do
      [ -f "$f" ] && { echo "--- $f (last 15 lines)"; tail -n 15 "$f"; }
    done
  fi
  rm -rf "$W"
  exit $rc
}
trap on_exit EXIT

# --- munge: a key of our own, a socket in the work folder --------------------------------------
mkdir -p "$W/munge" "$W/state" "$W/spool" "$W/logs"
chmod 0700 "$W/munge"
head -c 1024 /dev/urandom > "$W/munge/munge.key"
chmod 0400 "$W/munge/munge.key"
SOCK=$W/munge/munge.socket
munged --foreground --force --key-file="$W/munge/munge.key" --socket="$SOCK" \
  --pid-file="$W/munge/munged.pid" --log-file="$W/munge/munged.log" --seed-file="$W/munge/munged.seed" \
  > "$W/munged.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 50); do [ -S "$SOCK" ] && break; sleep 0.1; done
[ -S "$SOCK" ] || fail "munged did not open $SOCK"

# --- slurm.conf: this machine as the one node, its real CPUs and memory ------------------------
NODE=$(hostname -s)
CPUS=$(nproc)
MEM_MB=$(awk '/MemTotal/ {print int($2 / 1024) - 512}' /proc/meminfo)
export SLURM_CONF=$W/slurm.conf
cat > "$SLURM_CONF" <<EOF
ClusterName=railrig-test
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCK
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$W/jobcomp.txt
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -c -f "$SLURM_CONF" > "$W/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" > "$W/slurmd.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 100); do
  sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
  sleep 0.2
done
sinfo -h -o '%t' | grep -qE '^idle' || fail "the node did not come up: $(sinfo 2>&1)"
say "cluster up: node $NODE, $CPUS CPUs, $MEM_MB MB"

# --- the study: 80 runs of 60 s, four shards ---------------------------------------------------
SPEC=$W/spec.toml
cat > "$SPEC" <<EOF
config = "$ROOT/rig/config/default.toml"
actuator = "semi-active"
duration_s = 60
controllers = ["passive", "skyhook_continuous", "hinf", "nonfragile_hinf"]
tracks = ["low", "high"]
seeds = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
speeds_kmh = [300]
EOF
SHARDS=4
OUT=$W/out
# As docs/study-at-scale.md says, with the log folder and one CPU per task (two tasks at a time
# on this node) given on the command line.
submit() { # submit ARRAY -> job id
  sbatch --parsable --array="$1" --cpus-per-task=1 --mem=1G --output="$W/logs/%A_%a.log" \
    --export="ALL,SHARDS=$SHARDS,RIG=$RIG" deploy/study/slurm.sbatch "$SPEC" "$OUT"
}
runs_in() { find "$OUT/shard-$1/runs" -name '*.json' 2>/dev/null | wc -l; }
state_of() { scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -1; }
wait_until() { # wait_until SECONDS WHAT COMMAND...
  local limit=$1 what=$2; shift 2
  local t0=$SECONDS
  until "$@"; do
    [ $((SECONDS - t0)) -lt "$limit" ] || fail "waited $limit s for $what"
    sleep 0.1
  done
}
running_with_runs() { [ "$(state_of "$1")" = RUNNING ] && [ "$(runs_in "$2")" -ge 2 ]; }
all_done() { [ -z "$(squeue -h -j "$1" 2>/dev/null)" ]; }

T_SUBMIT=$SECONDS
JID=$(submit "0-$((SHARDS - 1))")
say "submitted array job $JID (shards 0..$((SHARDS - 1)))"

# Fault 1: cancel shard 1 once it has written two runs and before it finished.
wait_until 120 "shard 1 running with 2 runs" running_with_runs "${JID}_1" 1
scancel "${JID}_1"
wait_until 30 "shard 1 cancelled" bash -c "[ \"\$(scontrol show job ${JID}_1 | grep -o 'JobState=[A-Z]*')\" = JobState=CANCELLED ]"
CANCELLED_AT=$(runs_in 1)
say "cancelled ${JID}_1 with $CANCELLED_AT of its runs written"

# Fault 2: drain the node while shards wait; nothing new starts until it is resumed.
scontrol update NodeName="$NODE" State=DRAIN Reason="railrig test drain"
sleep 3
for i in 2 3; do
  s=$(state_of "${JID}_$i")
  [ "$s" = PENDING ] || [ "$s" = RUNNING ] || [ "$s" = COMPLETED ] || fail "shard $i is $s while drained"
done
PENDING_WHILE_DRAINED=$(squeue -h -j "$JID" -t PENDING | wc -l)
[ "$PENDING_WHILE_DRAINED" -ge 1 ] || fail "no task waited while the node was drained"
scontrol update NodeName="$NODE" State=RESUME
say "drained 3 s with $PENDING_WHILE_DRAINED task(s) pending, resumed"

# Fault 3: SIGKILL shard 2's rig inside its step, then requeue the task.
wait_until 120 "shard 2 running with 2 runs" running_with_runs "${JID}_2" 2
pkill -KILL -f -- "--shard 2/$SHARDS" || fail "no rig process of shard 2 to kill"
wait_until 30 "shard 2 failed" bash -c "[ \"\$(scontrol show job ${JID}_2 | grep -o 'JobState=[A-Z]*')\" = JobState=FAILED ]"
KILLED_AT=$(runs_in 2)
scontrol requeue "${JID}_2"
# A requeued job waits about two minutes (its BeginTime) before it is eligible again; an
# operator who wants it now says so.
scontrol update JobId="${JID}_2" StartTime=now
say "killed shard 2's rig with $KILLED_AT of its runs written, requeued it"

wait_until 600 "the array job" all_done "$JID"
# The cancelled shard, resubmitted alone: the same SHARDS, so the same slice.
JID1=$(submit 1)
wait_until 600 "the resubmitted shard 1" all_done "$JID1"
WALL=$((SECONDS - T_SUBMIT))
for i in $(seq 0 $((SHARDS - 1))); do
  n=$(runs_in "$i")
  [ "$n" -gt 0 ] || fail "shard $i wrote no runs"
  grep -q "shard $i/$SHARDS" "$W"/logs/*_"$i".log || fail "no log of shard $i says its slice"
done
say "every shard ran: $(for i in $(seq 0 $((SHARDS - 1))); do printf '%s ' "$(runs_in "$i")"; done)runs"
# The restarts went on where the faults stopped them: the runs written before were skipped.
skipped_in() { sed -n 's/.*: \([0-9]*\) done before (skipped).*/\1/p' "$1" | tail -1; }
s1=$(skipped_in "$W/logs/${JID1}_1.log")
s2=$(skipped_in "$W/logs/${JID}_2.log")
[ "${s1:-0}" -ge "$CANCELLED_AT" ] || fail "resubmitted shard 1 skipped ${s1:-0} runs, $CANCELLED_AT were written"
[ "${s2:-0}" -ge "$KILLED_AT" ] || fail "requeued shard 2 skipped ${s2:-0} runs, $KILLED_AT were written"
say "restarts skipped what was written: shard 1 $s1 (cancelled at $CANCELLED_AT), shard 2 $s2 (killed at $KILLED_AT)"

# --- merged against one machine ----------------------------------------------------------------
RIG=$RIG deploy/study/merge.sh "$OUT" > "$W/merge.txt"
t0=$(date +%s.%N)
"$RIG" study "$SPEC" --out "$W/single" --jobs "$CPUS" > "$W/single.txt"
t1=$(date +%s.%N)
RATE=$(awk -v a="$t0" -v b="$t1" -v c="$CPUS" 'BEGIN {printf "%.0f", 80 / ((b - a) * c / 3600)}')
say "one machine: 80 runs of 60 s in $(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.1f", b - a}') s on $CPUS cores: $RATE runs per core-hour"
TOTAL=$(find "$OUT"/shard-*/runs -name '*.json' | wc -l)
UNIQUE=$(find "$OUT"/shard-*/runs -name '*.json' -printf '%f\n' | sort -u | wc -l)
DUPLICATED=$((TOTAL - UNIQUE))
MISSING=$((80 - UNIQUE))
[ "$DUPLICATED" = 0 ] && [ "$MISSING" = 0 ] || fail "$TOTAL run files, $UNIQUE distinct, in the shards (80 runs)"
for f in study.json study.md study_sperling.svg; do
  cmp "$OUT/merged/$f" "$W/single/$f" || fail "merged $f differs from one machine's"
done
[ "$(find "$OUT/merged/runs" -name '*.json' | wc -l)" = 80 ] || fail "merged runs/ is not 80 files"
say "merge of $TOTAL run files ($UNIQUE distinct) equals one machine's study.json, study.md, study_sperling.svg"

# --- a damaged shard is refused at the merge ---------------------------------------------------
victim=$(find "$OUT/shard-3/runs" -name '*.json' | sort | head -1)
truncate -s 100 "$victim"
if "$RIG" study merge "$OUT"/shard-* --out "$W/merged-damaged" 2> "$W/damaged.err"; then
  fail "a truncated run file was merged"
fi
grep -q "$(basename "$victim")" "$W/damaged.err" || fail "the merge did not name the damaged file: $(cat "$W/damaged.err")"
say "a truncated run file is refused: $(head -c 200 "$W/damaged.err")"
say "figures: tasks $((SHARDS + 1)) (array of $SHARDS, shard 1 resubmitted) + 1 requeue, runs 80, wall ${WALL} s from submission to the last task; faults: cancel (shard 1), SIGKILL + requeue (shard 2), drain + resume; runs duplicated = $DUPLICATED, missing = $MISSING, merge equal = true"
say "ok"
