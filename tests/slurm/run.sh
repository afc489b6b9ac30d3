#!/usr/bin/env bash
# The Slurm recipe (deploy/slurm/) on a real single-node Slurm: Debian's
# slurm-wlm and munge, a controller and a node daemon started here in a
# temporary directory, then
#   1. the job array of deploy/slurm/submit.sh on a small sweep (3 shards)
#      and its merge job: the merged dataset must be byte-identical to a
#      single-process `rotordaq dataset` run of the same sweep;
#   2. a second submission with one task cancelled midway: the merge job
#      must fail loudly (not pend forever); the documented rerun of that
#      index (`submit.sh SWEEP OUT N I`) resumes the shard and its merge
#      must again be byte-identical to the single-process run.
# The daemons are stopped by PID on exit. Skips (exit 0, with a notice)
# when not root or without apt-get; under CI=true it never skips.
# Closes with `slurm: N passed, N failed`.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD

skip() {
    if [ "${CI:-}" = true ]; then
        echo "slurm: cannot run under CI: $*" >&2
        exit 1
    fi
    echo "slurm: skipped: $*"
    exit 0
}
[ "$(id -u)" -eq 0 ] || skip "needs root (installs slurm-wlm and munge, runs slurmd)"
command -v apt-get >/dev/null || skip "needs apt-get (Debian's slurm-wlm and munge)"

t0=$SECONDS
phase_start=$SECONDS
phase() { # prints the time of the phase that ends here
    echo "slurm: phase $1: $((SECONDS - phase_start)) s"
    phase_start=$SECONDS
}

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        slurm-wlm munge >/dev/null
fi
phase install

BIN=${ROTORDAQ:-${CARGO_TARGET_DIR:-$repo/target}/release/rotordaq}
if [ ! -x "$BIN" ]; then
    cargo build --release --quiet
fi
BIN=$(realpath "$BIN")
phase build

T=$(mktemp -d /tmp/rotordaq-slurm.XXXXXX)
pids=()
cleanup() {
    local rc=$?
    for pid in "${pids[@]}"; do
        kill "$pid" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null || true
    done
    if [ "$rc" -ne 0 ] && [ -d "$T" ]; then
        for f in "$T"/*.log; do
            [ -f "$f" ] || continue
            echo "--- $f (last 30 lines)"
            tail -n 30 "$f"
        done
    fi
    rm -rf "$T"
    exit "$rc"
}
trap cleanup EXIT
# A signal ends through exit, so the EXIT trap stops the daemons then too.
trap 'exit 143' TERM INT HUP

# --- a single-node Slurm in $T ------------------------------------------
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(($(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 * 9 / 10))
mkdir -p "$T/munge" "$T/state" "$T/spool"
chmod 700 "$T/munge"
head -c 1024 /dev/urandom >"$T/munge/munge.key"
chmod 400 "$T/munge/munge.key"
cat >"$T/slurm.conf" <<EOF
ClusterName=rotordaq-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$T/munge/munge.socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MailProg=/bin/true
KillWait=5
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$T/slurm.conf

munged --foreground --force --socket="$T/munge/munge.socket" \
    --key-file="$T/munge/munge.key" --log-file="$T/munged.log" \
    --pid-file="$T/munge/munged.pid" --seed-file="$T/munge/munged.seed" \
    >>"$T/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [ -S "$T/munge/munge.socket" ] && break; sleep 0.1; done
[ -S "$T/munge/munge.socket" ] || { echo "slurm: munged did not start" >&2; exit 1; }
slurmctld -D -f "$SLURM_CONF" >>"$T/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" >>"$T/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 300); do
    state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 0.2
done
if [ "$state" != idle ]; then
    echo "slurm: node $host not idle after 60 s (state \`$state\`)" >&2
    sinfo -N -l >&2 || true
    exit 1
fi
echo "slurm: node $host idle: $cpus CPU(s), ${mem_mb} MB"
phase daemons

# --- the sweep and its single-process reference ----------------------------
# The reference sweep's axes on 10 short runs (1 s of output each).
sed -e "s|^base = .*|base = \"$repo/configs/paper_case1_loose.toml\"|" \
    -e 's|^samples = .*|samples = 5|' \
    -e 's|^"run.solver.duration" = .*|"run.solver.duration" = 1.0|' \
    -e 's|^"run.solver.run_in" = .*|"run.solver.run_in" = 0.02|' \
    configs/sweeps/reference_200.toml >"$T/sweep.toml"
N=3
# CPUs per task scaled to the node: all shards at once where it has the cores.
export ROTORDAQ=$BIN ROTORDAQ_ARGS=--features CPUS=$((cpus >= N ? cpus / N : 1))
"$BIN" dataset "$T/sweep.toml" -o "$T/single" --jobs "$cpus" --features >/dev/null 2>"$T/single.log"
runs=$(wc -l <"$T/single/manifest.jsonl")
echo "slurm: single-process reference: $runs runs; shards: $N tasks of $CPUS CPU(s)"
phase reference

passed=0
failed=0
check() { # NAME: records the result of the last command
    if [ "$1" = ok ]; then
        passed=$((passed + 1))
        echo "slurm: ok: $2"
    else
        failed=$((failed + 1))
        echo "slurm: FAILED: $2"
    fi
}

# sha256 of every file under DIR (relative paths), sorted.
sums() { (cd "$1" && find . -type f ! -name .lock -print0 | sort -z | xargs -0 sha256sum); }

same_as_single() { # DIR: byte-identical to the single-process run?
    if diff <(sums "$T/single") <(sums "$1") >"$T/diff.txt"; then
        return 0
    fi
    cat "$T/diff.txt"
    return 1
}

wait_jobs() { # JOB...: waits until none is pending or running (10 min)
    local deadline=$((SECONDS + 600))
    while [ -n "$(squeue -h -j "$(
        IFS=,
        echo "$*"
    )" -o %i 2>/dev/null)" ]; do
        if [ $SECONDS -ge $deadline ]; then
            echo "slurm: jobs $* not finished after 10 min:" >&2
            squeue -l >&2 || true
            return 1
        fi
        sleep 0.5
    done
}

job_state() { scontrol show job "$1" | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -1; }

submit() { # OUT [INDICES]: sets ARRAY_JOB and MERGE_JOB
    local out
    out=$(deploy/slurm/submit.sh "$T/sweep.toml" "$@")
    echo "$out"
    eval "$(grep -E '^(ARRAY|MERGE)_JOB=[0-9]+$' <<<"$out")"
}

# --- 1. the job array and its merge -----------------------------------------
submit "$T/out1" "$N"
wait_jobs "$ARRAY_JOB" "$MERGE_JOB"
ms=$(job_state "$MERGE_JOB")
if [ "$ms" = COMPLETED ] && same_as_single "$T/out1/all"; then
    check ok "array of $N shards + merge (job $MERGE_JOB $ms) byte-identical to the single-process run ($(sums "$T/single" | wc -l) files)"
else
    check fail "array of $N shards + merge: merge job $MERGE_JOB $ms"
    tail -n 20 "$T"/out1/logs/* || true
fi
phase "1 (array + merge)"

# --- 2. a task cancelled midway, rerun the documented way -------------------
# The shard with the most runs, cancelled once it has finished one.
best=0
most=0
for ((i = 0; i < N; i++)); do
    k=$("$BIN" dataset "$T/sweep.toml" --dry-run --shard "$i/$N" | tail -n +2 | grep -c . || true)
    if [ "$k" -gt "$most" ]; then best=$i most=$k; fi
done
submit "$T/out2" "$N"
man="$T/out2/shard-$best/manifest.jsonl"
deadline=$((SECONDS + 600))
lines() { if [ -f "$1" ]; then wc -l <"$1"; else echo 0; fi; }
while [ "$(lines "$man")" -lt 1 ] && [ $SECONDS -lt $deadline ]; do
    sleep 0.05
done
scancel "${ARRAY_JOB}_$best"
wait_jobs "$ARRAY_JOB" "$MERGE_JOB"
done_at_cancel=$(lines "$man")
echo "slurm: cancelled task ${ARRAY_JOB}_$best with $done_at_cancel of its $most runs done"
ts=$(job_state "${ARRAY_JOB}_$best")
ms=$(job_state "$MERGE_JOB")
log="$T/out2/logs/rotordaq-merge-$MERGE_JOB.log"
if [ "$ts" = CANCELLED ] && [ "$done_at_cancel" -lt "$most" ] && [ "$ms" = FAILED ] &&
    grep -q "run(s) missing" "$log" && [ ! -e "$T/out2/all/manifest.jsonl" ]; then
    check ok "cancelled task ($ts, $done_at_cancel/$most runs): merge job failed loudly instead of pending: $(grep -m1 'FAILED' "$log")"
else
    check fail "cancelled task: task $ts with $done_at_cancel/$most runs, merge job $ms"
    cat "$log" || true
fi
submit "$T/out2" "$N" "$best"
wait_jobs "$ARRAY_JOB" "$MERGE_JOB"
ms=$(job_state "$MERGE_JOB")
tlog="$T/out2/logs/rotordaq-dataset-${ARRAY_JOB}_$best.log"
if [ "$ms" = COMPLETED ] && same_as_single "$T/out2/all" &&
    grep -q "$done_at_cancel already done" "$tlog"; then
    check ok "rerun of shard $best resumed ($done_at_cancel runs kept) and its merge is byte-identical to the single-process run"
else
    check fail "rerun of shard $best: merge job $ms"
    tail -n 20 "$tlog" "$T"/out2/logs/rotordaq-merge-*.log || true
fi
phase "2 (cancel + rerun + merge)"

echo "slurm: total $((SECONDS - t0)) s"
echo "slurm: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
