#!/bin/bash
# deploy/slurm/*.sbatch under a real Slurm: a one-node cluster on localhost (munged,
# slurmctld and slurmd of Debian's slurm-wlm and munge, installed if missing, with their
# own config, key and state in a temp folder, stopped at the end), then
#  1. the build array over the dev corpus (4 tasks) and the merge job after it
#     (--dependency=afterok): the dataset must equal a single `uvu build`, byte for byte;
#  2. the same with task 1 cancelled mid-way and submitted again alone: it resumes (its
#     log says how many inputs it skipped) and the merge gives the same bytes again.
# Needs root (the daemons) and target/debug/uvu (cargo build). Where the cluster cannot
# start it says SKIPPED and exits 0, except under CI, where that is an error.
#
#   bash scripts/slurm-local.sh [CORPUS]        (default ../shared/data)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
corpus=${1:-$repo/../shared/data}
uvu=$repo/target/debug/uvu

skip() {
    if [ -n "${CI:-}" ]; then
        echo "slurm-local: $1 (CI must run this)" >&2
        exit 1
    fi
    echo "SKIPPED slurm-local: $1"
    exit 0
}

[ -x "$uvu" ] || skip "no $uvu (cargo build first)"
[ -d "$corpus" ] || skip "no corpus at $corpus"
[ "$(id -u)" = 0 ] || skip "not root: the Slurm and munge daemons need it"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 ||
        { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q slurm-wlm munge >/dev/null 2>&1; } ||
        skip "could not install slurm-wlm and munge with apt-get"
fi

tmp=$(mktemp -d /tmp/uvu-slurm.XXXXXX)
chmod 755 "$tmp"
export SLURM_CONF=$tmp/slurm.conf
cleanup() {
    scontrol shutdown >/dev/null 2>&1 || true
    [ -f "$tmp/munge/munged.pid" ] && kill "$(cat "$tmp/munge/munged.pid")" 2>/dev/null || true
    sleep 1
    rm -rf "$tmp"
}
trap cleanup EXIT

# munged as the munge user, its own key and socket.
mkdir -p "$tmp/munge" "$tmp/state" "$tmp/spool" "$tmp/logs"
chown munge:munge "$tmp/munge"
chmod 711 "$tmp/munge"
runuser -u munge -- mungekey -c -k "$tmp/munge/munge.key"
runuser -u munge -- munged --socket="$tmp/munge/munge.sock" --key-file="$tmp/munge/munge.key" \
    --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/munge/munged.log" \
    --seed-file="$tmp/munge/munged.seed" || skip "munged did not start"

node=$(hostname -s)
cat >"$SLURM_CONF" <<EOF
ClusterName=uvu-local
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.sock
CredType=cred/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/logs/slurmctld.log
SlurmdLogFile=$tmp/logs/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
NodeName=$node NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=1024 State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -f "$SLURM_CONF" || skip "slurmctld did not start ($tmp/logs/slurmctld.log)"
slurmd -f "$SLURM_CONF" || skip "slurmd did not start"
for _ in $(seq 60); do
    sinfo -h -o %t 2>/dev/null | grep -q idle && break
    sleep 0.5
done
sinfo -h -o %t | grep -q idle || skip "the node did not come up: $(sinfo 2>&1)"
echo "slurm-local: one-node cluster $node up ($(sinfo -V))"

# Until no task of job $1 is queued or running; then the states of its tasks, one a line.
wait_job() {
    for _ in $(seq 1200); do
        [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && break
        sleep 0.5
    done
    scontrol -o show job "$1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2
}

export UVU=$uvu UVU_SOURCE=bvh UVU_INPUT=$corpus
export UVU_BUILD_ARGS="--pipeline $repo/pipelines/dev.toml --chunk-files 4"
submit() { sbatch --parsable --output="$tmp/logs/%x-%A_%a.log" "$@"; }

# Files of a dataset folder (not build.json, not the working chunks), compared byte for byte.
same_dataset() {
    local a=$1 b=$2
    diff <(cd "$a" && find . -maxdepth 1 -type f ! -name build.json | sort) \
        <(cd "$b" && find . -maxdepth 1 -type f ! -name build.json | sort)
    (cd "$a" && find . -maxdepth 1 -type f ! -name build.json) | while read -r f; do
        cmp "$a/$f" "$b/$f"
    done
}

"$uvu" build --source bvh --input "$corpus" --out "$tmp/single" $UVU_BUILD_ARGS >/dev/null

echo "slurm-local: 1. array of 4 + merge after it"
export UVU_OUT=$tmp/run1
array=$(submit --array=0-3 "$repo/deploy/slurm/build.sbatch")
merge=$(submit --dependency="afterok:$array" "$repo/deploy/slurm/merge.sbatch")
states=$(wait_job "$array" | sort -u)
[ "$states" = COMPLETED ] || { cat "$tmp"/logs/uvu-build-*; echo "array: $states" >&2; exit 1; }
[ "$(wait_job "$merge")" = COMPLETED ] || { cat "$tmp"/logs/uvu-merge-*; exit 1; }
same_dataset "$tmp/single" "$UVU_OUT/dataset"
echo "slurm-local: merged dataset == single build ($(ls "$UVU_OUT/dataset" | wc -l) files)"

echo "slurm-local: 2. task 1 cancelled mid-way, then submitted again"
export UVU_OUT=$tmp/run2
array=$(submit --array=0-3 "$repo/deploy/slurm/build.sbatch")
for _ in $(seq 2400); do
    ls "$UVU_OUT"/shard-1/.chunks/*/done.json >/dev/null 2>&1 && break
    sleep 0.05
done
scancel "${array}_1"
wait_job "$array" >/dev/null
state=$(scontrol -o show job "${array}_1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
[ "$state" = CANCELLED ] || { echo "task 1 ended $state before it could be cancelled" >&2; exit 1; }
if "$uvu" merge $(printf -- '--data %s ' "$UVU_OUT"/shard-*) --out "$tmp/partial" 2>/dev/null; then
    echo "merge of an incomplete part succeeded" >&2
    exit 1
fi
again=$(UVU_SHARDS=4 submit --array=1 "$repo/deploy/slurm/build.sbatch")
merge=$(submit --dependency="afterok:$again" "$repo/deploy/slurm/merge.sbatch")
[ "$(wait_job "$again")" = COMPLETED ] || { cat "$tmp"/logs/uvu-build-"$again"*; exit 1; }
grep -h "already done and skipped" "$tmp"/logs/uvu-build-"$again"_1.log ||
    { echo "the resubmitted task did not resume" >&2; exit 1; }
[ "$(wait_job "$merge")" = COMPLETED ] || { cat "$tmp"/logs/uvu-merge-*; exit 1; }
same_dataset "$tmp/single" "$UVU_OUT/dataset"
echo "slurm-local: resumed task + merge == single build"
