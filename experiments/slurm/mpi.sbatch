#!/usr/bin/env bash
# The same sweep as one MPI job instead of an array: rank 0 hands out blocks
# of trials to the other ranks as they free up (dynamic balance across
# nodes) and writes the outputs itself. One rank per node, each with its
# node's cores as OpenMP threads; rank 0 computes nothing, so give it a small
# share (here it shares the first node).
#SBATCH --job-name=usvdmpc-mpi
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=16
#SBATCH --time=04:00:00
#SBATCH --output=slurm-%j-mpi.out
set -euo pipefail
: "${USVDMPC:?}" "${SWEEP:?}" "${RESULTS:?}"
mkdir -p "$RESULTS"
# One extra rank on the first node for the coordinator.
srun --ntasks=$((SLURM_NNODES + 1)) --overlap "$USVDMPC" sweep "$SWEEP" --mpi \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --no-progress \
  --out "$RESULTS/summary.json" --trials-out "$RESULTS/trials.jsonl"
