#!/usr/bin/env bash
# Writes the outputs that a refactor must leave unchanged, for one binary:
#   scripts/reference-outputs.sh BIN OUT_DIR
# then compare two such directories, timing aside:
#   /usr/bin/python3 scripts/compare-outputs.py BEFORE_DIR AFTER_DIR
# The set: the paper scenarios (three algorithms; CUSUM with gusts), the
# curved path, the 48-vessel fleet, CyberShip II with faults, an 8-trial
# sigma_sweep and a 6-trial detector_sweep (summaries and trials lines), and
# a 100-trial worst-case search.
set -euo pipefail
bin=$(realpath "$1")
out=$2
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ex=$root/experiments
mkdir -p "$out"
run() { local name=$1; shift; "$bin" run "$@" --out "$out/$name.json" --quiet; }
run paper "$ex/paper.json"
for a in dmpc_pv decentralized dmpc_no_pv; do
  run "paper_faults_$a" "$ex/paper_faults.json" --set "algorithm=$a"
done
run paper_faults_cusum_gust "$ex/paper_faults.json" --set pv.detector=cusum \
  --set disturbance.gust.std=0.02
run paper_turns "$ex/paper_turns.json"
run fleet48 "$ex/fleet48.json"
run cybership2_faults "$ex/cybership2_faults.json"
"$bin" sweep "$ex/sigma_sweep.json" --trials 8 --threads 2 --no-progress \
  --out "$out/sigma_sweep.json" --trials-out "$out/sigma_sweep.jsonl"
"$bin" sweep "$ex/detector_sweep.json" --trials 6 --threads 2 --no-progress \
  --out "$out/detector_sweep.json" --trials-out "$out/detector_sweep.jsonl"
/usr/bin/python3 - "$ex/search_stealthy.json" "$out/search_100.input.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
doc["budget"] = 100
json.dump(doc, open(sys.argv[2], "w"), indent=1)
PY
# Relative names: the worst trial's line records the search file as given.
(cd "$out" && "$bin" search search_100.input.json --seed 3 --threads 2 --out search_100.json \
  > /dev/null)
echo "reference-outputs: $(ls "$out" | wc -l) files in $out"
