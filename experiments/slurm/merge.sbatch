#!/usr/bin/env bash
# Joins the shards of a sweep once every array task has ended well
# (submit.sh makes it depend on the array with afterok): the merged summary
# equals the unsharded run's, meta and solve times aside, and the trials
# files become one, in (cell, trial) order.
#SBATCH --job-name=usvdmpc-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:30:00
#SBATCH --output=slurm-%j-merge.out
set -euo pipefail
: "${USVDMPC:?}" "${SHARDS:?}" "${RESULTS:?}"
summaries=() trials=()
for ((k = 0; k < SHARDS; ++k)); do
  summaries+=("$RESULTS/shard_$k.json")
  trials+=("$RESULTS/shard_$k.jsonl")
done
"$USVDMPC" merge "${summaries[@]}" --out "$RESULTS/summary.json"
"$USVDMPC" merge "${trials[@]}" --out "$RESULTS/trials.jsonl"
"$USVDMPC" export "$RESULTS/summary.json" --csv "$RESULTS/cells.csv"
