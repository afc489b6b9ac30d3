#!/bin/bash
# One Slurm array task per shard of a `rotordaq dataset` sweep.
#
# Submit through deploy/slurm/submit.sh, which passes the shard count N
# explicitly (a resubmitted single index must still run shard I of N, not
# of the resubmitted array's size), resolves the paths and sets the CPUs:
#
#   sbatch --array=0-15 --cpus-per-task=8 rotordaq-dataset.sbatch SWEEP OUT N [ARGS...]
#
# Task I writes OUT/shard-I and resumes it when it already holds finished
# runs (after a requeue, a cancel or a node failure nothing is redone).
# Extra ARGS go to `rotordaq dataset` (e.g. --features).
# No --mem or --time here: a fixed request larger than a node or a
# partition's limit pends forever; pass them to submit.sh when needed.
#SBATCH --job-name=rotordaq-dataset
#SBATCH --cpus-per-task=1
#SBATCH --requeue
#SBATCH --open-mode=append
set -euo pipefail
if [ $# -lt 3 ]; then
    echo "usage: sbatch --array=0-(N-1) rotordaq-dataset.sbatch SWEEP OUT N [ARGS...]" >&2
    exit 2
fi
SWEEP=$1
OUT=$2
N=$3
shift 3
if ! [[ $N =~ ^[1-9][0-9]*$ ]]; then
    echo "rotordaq-dataset: shard count N \`$N\`: expected an integer >= 1" >&2
    exit 2
fi
I=${SLURM_ARRAY_TASK_ID:?not an array task: submit with --array=0-$((N - 1))}
if [ "$I" -ge "$N" ]; then
    echo "rotordaq-dataset: array index $I is not a shard of N=$N (0..$((N - 1)))" >&2
    exit 2
fi
# The binary on the compute node: ROTORDAQ (submit.sh exports an absolute
# path), else `rotordaq` on the node's PATH.
ROTORDAQ=${ROTORDAQ:-rotordaq}
if ! command -v "$ROTORDAQ" >/dev/null; then
    echo "rotordaq-dataset: \`$ROTORDAQ\` not found on $(hostname); set ROTORDAQ=/path/to/rotordaq (a path the compute nodes see)" >&2
    exit 2
fi
echo "rotordaq-dataset: job ${SLURM_ARRAY_JOB_ID}_$I on $(hostname): shard $I/$N, ${SLURM_CPUS_PER_TASK:-1} worker(s), restart ${SLURM_RESTART_COUNT:-0}"
exec "$ROTORDAQ" dataset "$SWEEP" -o "$OUT/shard-$I" \
    --shard "$I/$N" --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
