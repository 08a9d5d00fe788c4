#!/usr/bin/env bash
# One shard of a sweep, as a task of a Slurm array job (submit.sh submits
# it). Array task K of N runs `usvdmpc sweep --shard K/N` with all the cores
# Slurm gave it and writes results/<sweep>/shard_K.json and shard_K.jsonl.
# --resume makes a requeued or restarted task (preemption, a node failure,
# a time limit) keep the trials its earlier attempt finished.
#SBATCH --job-name=usvdmpc-shard
#SBATCH --cpus-per-task=8
#SBATCH --mem-per-cpu=256M
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
: "${USVDMPC:?set USVDMPC to the usvdmpc binary}"
: "${SWEEP:?set SWEEP to the sweep file}"
: "${SHARDS:?set SHARDS to the number of shards (the array size)}"
: "${RESULTS:?set RESULTS to the output folder}"
k=${SLURM_ARRAY_TASK_ID:?not an array task}
mkdir -p "$RESULTS"
# SIGTERM (scancel, the time limit, preemption) lets the running trials finish
# and writes the summary with "complete": false; the requeued task resumes.
exec "$USVDMPC" sweep "$SWEEP" --shard "$k/$SHARDS" --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --no-progress --out "$RESULTS/shard_$k.json" --trials-out "$RESULTS/shard_$k.jsonl" --resume
