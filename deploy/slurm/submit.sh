#!/bin/bash
# Submits a `rotordaq dataset` sweep to Slurm as an N-task job array and a
# merge job after it.
#
#   deploy/slurm/submit.sh SWEEP OUT N [INDICES]
#
# SWEEP    the sweep file (on a file system the compute nodes see)
# OUT      the output directory: OUT/shard-I for task I, OUT/all merged,
#          OUT/logs the job logs
# N        the shard count, passed to every task explicitly
# INDICES  the array indices to (re)submit, e.g. `2` or `1,4-5`; default
#          0-(N-1). A shard that was cancelled or failed is rerun this way
#          (its finished runs are kept), with a fresh merge after it.
#
# Environment:
# CPUS         CPUs per task, default 1; each task runs `--jobs $CPUS`
# ROTORDAQ     the rotordaq binary, default the one on PATH here; the
#              compute nodes must see the same path
# ROTORDAQ_ARGS  extra `rotordaq dataset` arguments, e.g. `--features`
# SBATCH_ARGS  extra sbatch options for both jobs, e.g.
#              `--partition=short --time=4:00:00 --mem-per-cpu=1G`
#
# Prints `ARRAY_JOB=ID` and `MERGE_JOB=ID`.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
if [ $# -lt 3 ] || [ $# -gt 4 ]; then
    sed -n '5,22p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
fi
if ! command -v sbatch >/dev/null; then
    echo "submit.sh: sbatch not found: run this where Slurm's commands are (a login node)" >&2
    exit 2
fi
N=$3
if ! [[ $N =~ ^[1-9][0-9]*$ ]]; then
    echo "submit.sh: N \`$N\`: expected the shard count, an integer >= 1" >&2
    exit 2
fi
INDICES=${4:-0-$((N - 1))}
CPUS=${CPUS:-1}
if ! [[ $CPUS =~ ^[1-9][0-9]*$ ]]; then
    echo "submit.sh: CPUS \`$CPUS\`: expected an integer >= 1" >&2
    exit 2
fi
if [ ! -f "$1" ]; then
    echo "submit.sh: sweep file $1 not found" >&2
    exit 2
fi
SWEEP=$(realpath "$1")
OUT=$(realpath -m "$2")
ROTORDAQ=$(command -v "${ROTORDAQ:-rotordaq}" || true)
if [ -z "$ROTORDAQ" ]; then
    echo "submit.sh: no rotordaq binary: put it on PATH or set ROTORDAQ=/path/to/rotordaq (a path the compute nodes see)" >&2
    exit 2
fi
ROTORDAQ=$(realpath "$ROTORDAQ")
export ROTORDAQ
# Checks the sweep here, before anything is queued.
"$ROTORDAQ" dataset "$SWEEP" --dry-run >/dev/null
mkdir -p "$OUT/logs"
read -r -a extra <<<"${SBATCH_ARGS:-}"
read -r -a args <<<"${ROTORDAQ_ARGS:-}"
array=$(sbatch --parsable "${extra[@]}" --array="$INDICES" --cpus-per-task="$CPUS" \
    --output="$OUT/logs/%x-%A_%a.log" \
    "$here/rotordaq-dataset.sbatch" "$SWEEP" "$OUT" "$N" "${args[@]}")
array=${array%%;*}
merge=$(sbatch --parsable "${extra[@]}" --dependency="afterany:$array" \
    --output="$OUT/logs/%x-%j.log" \
    "$here/rotordaq-merge.sbatch" "$OUT" "$N")
merge=${merge%%;*}
echo "ARRAY_JOB=$array"
echo "MERGE_JOB=$merge"
