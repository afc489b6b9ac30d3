#!/bin/bash
# Joins the N shards of a deploy/slurm/submit.sh sweep into OUT/all.
#
#   sbatch --dependency=afterany:ARRAY_JOB rotordaq-merge.sbatch OUT N
#
# `afterany`, not `afterok`: a task that was cancelled or failed would
# leave an `afterok` merge pending forever (Slurm keeps it as
# DependencyNeverSatisfied even after the task is requeued and succeeds).
# Instead this job checks that every shard is there and complete and fails
# loudly, naming what is missing, when one is not; `rotordaq dataset merge`
# itself refuses missing, doubled or damaged runs.
#SBATCH --job-name=rotordaq-merge
#SBATCH --cpus-per-task=1
#SBATCH --open-mode=append
set -euo pipefail
if [ $# -ne 2 ]; then
    echo "usage: sbatch rotordaq-merge.sbatch OUT N" >&2
    exit 2
fi
OUT=$1
N=$2
ROTORDAQ=${ROTORDAQ:-rotordaq}
if ! command -v "$ROTORDAQ" >/dev/null; then
    echo "rotordaq-merge: \`$ROTORDAQ\` not found on $(hostname); set ROTORDAQ=/path/to/rotordaq" >&2
    exit 2
fi
shards=()
missing=()
for ((i = 0; i < N; i++)); do
    d="$OUT/shard-$i"
    if [ -f "$d/sweep.json" ] && [ -f "$d/manifest.jsonl" ]; then
        shards+=("$d")
    else
        missing+=("shard-$i")
    fi
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "rotordaq-merge: FAILED: ${#missing[@]} of $N shard(s) never started in $OUT: ${missing[*]}" >&2
    echo "rotordaq-merge: rerun them with deploy/slurm/submit.sh SWEEP $OUT $N INDICES" >&2
    exit 1
fi
if ! "$ROTORDAQ" dataset merge "${shards[@]}" -o "$OUT/all"; then
    echo "rotordaq-merge: FAILED: the shards of $OUT are incomplete (see above); rerun the unfinished ones with deploy/slurm/submit.sh SWEEP $OUT $N INDICES" >&2
    exit 1
fi
echo "rotordaq-merge: $OUT/all complete ($N shards)"
