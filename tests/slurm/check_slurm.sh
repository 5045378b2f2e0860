#!/usr/bin/env bash
# The README's SLURM recipe, run for real: installs SLURM and munge (Debian), starts a one-node
# cluster on this machine, submits the README's job array (a small campaign of 2 mm runs in 4
# shards) and its dependent merge, and checks that the merged campaign holds the same runs,
# bit for bit, as the same campaign run without SLURM. The cluster is torn down on exit.
# Usage: bash tests/slurm/check_slurm.sh   (as root; builds target/release/shatter if missing)
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$(pwd)

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        slurmctld slurmd slurm-client munge >/dev/null
fi
[ -x "${CARGO_TARGET_DIR:-target}/release/shatter" ] || cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-$root/target}/release"

work=$(mktemp -d /tmp/shatter-slurm.XXXXXX)
conf="$work/slurm.conf"
export SLURM_CONF="$conf"
pids=()
teardown() {
    scancel --quiet --user=root 2>/dev/null || true
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
    rm -rf "$work"
}
trap teardown EXIT

# munge: a key of this run's own, a daemon on a socket in the work folder.
mkdir -p "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
socket="$work/munge/munge.socket"
munged --force --key-file="$work/munge/munge.key" --socket="$socket" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
    --seed-file="$work/munge/munged.seed"
pids+=("$(cat "$work/munge/munged.pid")")

host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$work/state" "$work/spool"
cat >"$conf" <<EOF
ClusterName=shatter-check
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=check Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -f "$conf" >"$work/slurmctld.out" 2>&1 &
pids+=("$!")
slurmd -D -f "$conf" >"$work/slurmd.out" 2>&1 &
pids+=("$!")
for _ in $(seq 60); do
    sinfo --noheader --states=idle 2>/dev/null | grep -q . && break
    sleep 1
done
sinfo --noheader --states=idle | grep -q . || {
    echo "the one-node cluster did not come up:" >&2
    tail -20 "$work"/slurm*.out >&2
    exit 1
}

# A small campaign: 2 mm crystalline spheres, 2 energies x 2 realizations, in 4 shards.
cd "$work"
cat >campaign.toml <<'EOF'
seed = 7
realizations = 2
max_time_us = 60
[[samples]]
kind = "crystalline"
radius_mm = 2
energies_j = [0.2, 0.5]
EOF
# The README's job array, N = 4.
cat >shards.sh <<EOF
#!/bin/bash
#SBATCH --job-name=shatter-campaign
#SBATCH --array=0-3               # task ids 0..N-1, N = 4
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=$work/shard-%a.log
export PATH="$bin:\$PATH"
shatter --threads "\$SLURM_CPUS_PER_TASK" campaign campaign.toml \\
        --shard "\$SLURM_ARRAY_TASK_ID/4" --out "runs/c/shard-\$SLURM_ARRAY_TASK_ID"
EOF
jid=$(sbatch --parsable --chdir="$work" shards.sh)
merge=$(sbatch --parsable --chdir="$work" --output="$work/merge.log" \
    --dependency=afterany:"$jid" \
    --wrap "export PATH=$bin:\$PATH; shatter campaign merge runs/c/all runs/c/shard-* && shatter export runs/c/all")
for _ in $(seq 600); do
    [ -z "$(squeue --noheader --jobs="$jid,$merge" 2>/dev/null)" ] && break
    sleep 1
done
if [ -n "$(squeue --noheader --jobs="$jid,$merge" 2>/dev/null)" ]; then
    echo "the jobs did not finish within 10 minutes" >&2
    exit 1
fi
[ -f runs/c/all/runs.csv ] || {
    echo "the merge job wrote no runs/c/all/runs.csv:" >&2
    cat "$work"/merge.log "$work"/shard-*.log >&2
    exit 1
}

# The same campaign without SLURM, then the runs compared: every column but the wall times,
# and the fragments and breaks whole.
"$bin/shatter" --threads 1 campaign campaign.toml --out runs/ref >ref.log 2>&1
"$bin/shatter" export runs/ref >>ref.log 2>&1
results() {
    python3 - "$1" <<'PY'
import csv, sys
with open(sys.argv[1], newline="") as f:
    rows = list(csv.DictReader(f))
for r in sorted(rows, key=lambda r: (r["sample"], float(r["energy_j"]), int(r["realization"]))):
    print(",".join(f"{k}={v}" for k, v in r.items() if not k.startswith("wall_")))
PY
}
runs=$(results runs/c/all/runs.csv | wc -l)
[ "$runs" -eq 4 ] || { echo "the merged campaign holds $runs runs, expected 4" >&2; exit 1; }
diff <(results runs/c/all/runs.csv) <(results runs/ref/runs.csv) >&2 || {
    echo "the merged runs differ from the runs without SLURM" >&2
    exit 1
}
for f in fragments.csv breaks.csv; do
    cmp <(sort runs/c/all/$f) <(sort runs/ref/$f) || {
        echo "$f differs from the run without SLURM" >&2
        exit 1
    }
done
echo "SLURM recipe: 4 shards and the merge ran on a one-node cluster; the merged campaign's $runs runs, fragments and breaks equal the campaign run without SLURM"
