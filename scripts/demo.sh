#!/usr/bin/env bash
# The main job: builds the project and runs the paper scenarios, writing the
# run JSON under results/.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=$root/build
results=$root/results

"$root/scripts/install-deps.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$build" -j "$(nproc)" --target usvdmpc_cli
cli=$build/bin/usvdmpc

rm -rf "$results"
mkdir -p "$results"
"$cli" run "$root/experiments/paper.json" --out "$results/paper.json"
for algorithm in dmpc_pv dmpc_no_pv decentralized; do
  "$cli" run "$root/experiments/paper_faults.json" --set algorithm=$algorithm \
    --out "$results/paper_faults_$algorithm.json"
done
echo "results in $results"
