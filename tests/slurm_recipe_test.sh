#!/usr/bin/env bash
# The Slurm recipe of experiments/slurm, run without Slurm: each array task
# with the environment Slurm would give it, then the merge; the merged
# summary and trials file must equal an unsharded run.
#   bash tests/slurm_recipe_test.sh CLI SOURCE_DIR
set -u
cli=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/sweep.json" << 'JSON'
{"name": "recipe", "scenario": {"steps": 10, "horizon": {"np": 3, "nc": 2},
  "faults": [{"type": "bias", "link": [2, 4], "start": 4, "end": 8, "magnitude": 1.0}]},
 "seed": 5, "trials": 12, "grid": {"pv.sigma": [0.3, 0.6]},
 "random": {"faults[0].start": {"uniform_int": [3, 5]}}}
JSON
export USVDMPC=$cli SWEEP=$tmp/sweep.json SHARDS=3 RESULTS=$tmp/results SLURM_CPUS_PER_TASK=2
for k in 0 1 2; do
  SLURM_ARRAY_TASK_ID=$k bash "$src/experiments/slurm/shard.sbatch" > "$tmp/shard$k.log" 2>&1 ||
    { echo "FAIL: shard $k: $(tail -3 "$tmp/shard$k.log")"; exit 1; }
done
bash "$src/experiments/slurm/merge.sbatch" > "$tmp/merge.log" 2>&1 ||
  { echo "FAIL: merge: $(tail -3 "$tmp/merge.log")"; exit 1; }
"$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/one.json" --trials-out "$tmp/one.jsonl" > /dev/null
/usr/bin/python3 - "$tmp/one.json" "$RESULTS/summary.json" << 'PY' || { echo "FAIL: merged summary differs from one run"; exit 1; }
import json, sys
def strip(p):
    s = json.load(open(p)); s.pop("meta")
    for c in s["cells"]:
        c.pop("solve_time_us"); c.pop("cpu_time_us"); c["state"].pop("timing")
        for layer in ("upper", "lower"): c["state"]["solver"][layer].pop("wall_us")
    return s
sys.exit(0 if strip(sys.argv[1]) == strip(sys.argv[2]) and json.load(open(sys.argv[2]))["complete"] else 1)
PY
cmp -s "$tmp/one.jsonl" "$RESULTS/trials.jsonl" || { echo "FAIL: merged trials file differs"; exit 1; }
[[ $(wc -l < "$RESULTS/cells.csv") -eq 3 ]] || { echo "FAIL: cells.csv"; exit 1; }
# A requeued task resumes: rerunning shard 1 keeps its trials and runs none.
SLURM_ARRAY_TASK_ID=1 bash "$src/experiments/slurm/shard.sbatch" > "$tmp/again.log" 2>&1
grep -q "(0 run here)" "$tmp/again.log" || { echo "FAIL: a rerun shard ran trials again: $(head -1 "$tmp/again.log")"; exit 1; }
echo "slurm recipe: 3 shards merged == one run; a rerun shard resumes"
