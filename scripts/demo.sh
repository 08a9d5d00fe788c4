#!/usr/bin/env bash
# The main job: installs what is missing, builds (Release, build/), runs the paper scenarios —
# nominal, and the link-fault scenario with Algorithms 1, 2 and 3, CyberShip II's fault scenario with
# Algorithms 1 and 3 — and the σ sweep, and writes
# the JSON, the figures and a Markdown report under results/ (wiped first). Runs from any
# directory; on this 2-core machine it takes a few minutes.
#   scripts/demo.sh
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build=$root/build
results=$root/results
py=/usr/bin/python3
threads=$(nproc)
start=$(date +%s)
step() { echo "== [$(($(date +%s) - start)) s] $*"; }

step "dependencies"
"$root/scripts/install-deps.sh"

step "build (Release, $build)"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$build" -j "$threads" --target usvdmpc_cli
cli=$build/bin/usvdmpc

rm -rf "$results"
mkdir -p "$results"

step "paper scenario, nominal (Algorithm 1)"
"$cli" run experiments/paper.json --out "$results/paper.json"
for algorithm in dmpc_pv decentralized dmpc_no_pv; do
  step "paper fault scenario, $algorithm"
  "$cli" run experiments/paper_faults.json --set algorithm=$algorithm \
    --out "$results/paper_faults_$algorithm.json"
done
step "paper fault scenario, Algorithm 1 through the vessel dynamics (plant=dynamic)"
"$cli" run experiments/paper_faults.json --set plant=dynamic --quiet \
  --out "$results/paper_faults_dmpc_pv_dynamic.json"

for algorithm in dmpc_pv dmpc_no_pv; do
  step "CyberShip II fault scenario (dynamic plant, metres), $algorithm"
  "$cli" run experiments/cybership2_faults.json --set algorithm=$algorithm --quiet \
    --out "$results/cybership2_faults_$algorithm.json"
done

step "σ sweep (experiments/sigma_sweep.json, $threads threads)"
"$cli" sweep experiments/sigma_sweep.json --threads "$threads" \
  --out "$results/sigma_sweep_summary.json" --trials-out "$results/sigma_sweep_trials.jsonl"

step "figures and report"
"$py" analysis/report.py --out "$results/report.md" \
  --compare "$results/paper_faults_dmpc_pv.json" "$results/paper_faults_decentralized.json" \
            "$results/paper_faults_dmpc_no_pv.json" \
  --run "$results/paper.json" --run "$results/paper_faults_dmpc_pv.json" \
  --run "$results/paper_faults_dmpc_pv_dynamic.json" \
  --run "$results/cybership2_faults_dmpc_pv.json" --run "$results/cybership2_faults_dmpc_no_pv.json" \
  --summary "$results/sigma_sweep_summary.json" --trials "$results/sigma_sweep_trials.jsonl" \
  > /dev/null

figures=$(ls "$results/figures" | wc -l)
step "done"
echo
echo "results in $results/ ($(($(date +%s) - start)) s):"
echo "  report.md                 the report: every figure with what it shows, a table per sweep"
echo "  figures/                  $figures PNG figures (trajectory_*, formation_error_*, algorithms_*, roc_*, solve_time_*, ...)"
echo "  paper*.json               usvdmpc.run/2 documents of the paper scenarios"
echo "  sigma_sweep_summary.json  usvdmpc.summary/2 of the σ sweep; sigma_sweep_trials.jsonl one usvdmpc.trial/2 line per trial"
