#!/usr/bin/env bash
# Submits a sweep as an array of SHARDS shard jobs and a merge job that runs
# when all of them have ended well.
#   experiments/slurm/submit.sh SWEEP.json SHARDS RESULTS_DIR [sbatch options for the shards...]
# e.g. experiments/slurm/submit.sh experiments/detector_sweep.json 20 results/detector --time=00:30:00
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
sweep=$(realpath "$1") shards=$2 results=$(realpath -m "$3")
shift 3
usvdmpc=${USVDMPC:-$(realpath "$here/../../build/bin/usvdmpc")}
"$usvdmpc" validate "$sweep"   # a typo fails here, not in 20 queued jobs
export USVDMPC=$usvdmpc SWEEP=$sweep SHARDS=$shards RESULTS=$results
array=$(sbatch --parsable --array="0-$((shards - 1))" --export=ALL "$@" "$here/shard.sbatch")
merge=$(sbatch --parsable --dependency="afterok:${array%%;*}" --export=ALL "$here/merge.sbatch")
echo "shards: job $array (array 0-$((shards - 1))); merge: job $merge; results in $results"
