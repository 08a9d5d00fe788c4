#!/usr/bin/env bash
# Every document the CLI writes validates against analysis/schemas/ (draft 2020-12, Debian's
# python3-jsonschema), and documents with a missing required key, a wrong type, an unknown
# event type or status, or an extra key do not: the schemas can fail.
#   bash tests/schema_test.sh CLI SOURCE_DIR
set -u
cli=$1
src=$2
py=/usr/bin/python3
validate=$src/analysis/validate_schema.py
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
passes=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { passes=$((passes + 1)); }

if [[ ! -x $py ]] || ! "$py" -c 'import jsonschema; from jsonschema import Draft202012Validator' 2> /dev/null; then
  echo "FAIL: $py with jsonschema (draft 2020-12) is needed (scripts/install-deps.sh installs python3-jsonschema)"
  exit 1
fi
if [[ ! -x $cli ]]; then
  echo "FAIL: no usvdmpc CLI at $cli"
  exit 1
fi

# run NAME CMD...: runs a command, keeping its output; a failure is reported with its stderr.
run() {
  local name=$1
  shift
  if "$@" > "$tmp/$name.stdout" 2> "$tmp/$name.stderr"; then
    pass
    return 0
  fi
  fail "$name: exit $? from $*"
  sed 's/^/    /' "$tmp/$name.stderr" | tail -20
  return 1
}

run help "$py" "$validate" --help

# --- documents from the CLI -------------------------------------------------------------------
run run_paper "$cli" run "$src/experiments/paper.json" --set steps=20 --out "$tmp/paper.json" --quiet
run run_no_pv "$cli" run "$src/experiments/paper_faults.json" --set steps=35 --set algorithm=dmpc_no_pv \
  --out "$tmp/faults_no_pv.json" --quiet
# The dynamic plant with a compromised vessel: agent faults, declarations, isolation events.
run run_dynamic "$cli" run "$src/experiments/paper.json" --set steps=20 --set plant=dynamic \
  --set 'faults=[{"type": "compromised", "agent": 2, "start": 8, "end": 14, "magnitude": 0.8}]' \
  --out "$tmp/dynamic.json" --quiet
# Network conditions: latency with jitter, Bernoulli and burst loss (metrics.network,
# residuals with sent_step, the resolved network keys).
run run_network "$cli" run "$src/experiments/paper_faults.json" --set steps=25 \
  --set 'network.latency={"min": 0, "max": 2}' --set network.loss=0.05 \
  --set 'network.links=[{"link": [2, 4], "burst": {"p": 0.2, "r": 0.5}}]' --set pv.drop_timeout=3 \
  --out "$tmp/network.json" --quiet
cat > "$tmp/network_sweep.json" << 'EOF'
{
  "name": "network",
  "scenario": {"name": "network", "steps": 20},
  "seed": 4,
  "trials": 3,
  "grid": {"network.latency.fixed": [0, 1], "network.burst.p": [0, 0.1]}
}
EOF
run sweep_network "$cli" sweep "$tmp/network_sweep.json" --out "$tmp/network_summary.json" \
  --trials-out "$tmp/network_trials.jsonl" --threads 2 --no-progress

# A small sweep whose independent start/end draws make some trials invalid (status "invalid",
# metrics null, the cell's errors[]).
cat > "$tmp/small.json" << 'EOF'
{
  "name": "small",
  "scenario": {"name": "small", "steps": 20,
               "faults": [{"type": "drop", "link": [2, 4], "start": 10, "end": 15, "magnitude": 1.0}]},
  "seed": 3,
  "trials": 20,
  "grid": {"algorithm": ["dmpc_pv", "decentralized"]},
  "random": {"faults[0].start": {"uniform_int": [10, 16]}, "faults[0].end": {"uniform_int": [14, 22]}}
}
EOF
run sweep_small "$cli" sweep "$tmp/small.json" --out "$tmp/small_summary.json" \
  --trials-out "$tmp/small_trials.jsonl" --threads 2 --no-progress
if grep -q '"status":"invalid"' "$tmp/small_trials.jsonl" 2> /dev/null; then pass; else fail "the small sweep has no invalid trial"; fi

# A list of grids: two detectors, each over its own threshold, with fault-free twins.
ramp='[{"type": "ramp", "link": [2, 4], "start": 10, "end": 18, "magnitude": 0.15, "direction": 1.5707963267948966}]'
cat > "$tmp/detectors.json" << EOF
{
  "name": "detectors",
  "scenario": {"name": "detectors", "steps": 25},
  "seed": 9,
  "trials": 2,
  "grid": [
    {"pv.detector": ["threshold"], "pv.sigma": [0.2, 0.5], "faults": [[], $ramp]},
    {"pv.detector": ["cusum"], "pv.cusum.threshold": [0.3, 1.0], "faults": [[], $ramp]},
    {"algorithm": ["dmpc_no_pv"], "faults": [$ramp]}
  ]
}
EOF
run sweep_detectors "$cli" sweep "$tmp/detectors.json" --out "$tmp/detectors_summary.json" \
  --trials-out "$tmp/detectors_trials.jsonl" --threads 2 --no-progress

# Both layers on the reference backend: their records carry reference_solves and fallbacks.
run run_reference "$cli" run "$src/experiments/paper_faults.json" --set steps=20 \
  --set 'upper.solver="reference"' --set 'lower.solver="reference"' --out "$tmp/reference.json" --quiet
cat > "$tmp/backends.json" << 'EOF'
{"name": "backends", "scenario": {"name": "backends", "steps": 15}, "seed": 4, "trials": 2,
 "grid": {"upper.solver": ["ceres", "reference"], "lower.solver": ["ceres", "reference"]}}
EOF
run sweep_backends "$cli" sweep "$tmp/backends.json" --out "$tmp/backends_summary.json" \
  --trials-out "$tmp/backends_trials.jsonl" --threads 2 --no-progress
if grep -q '"fallbacks"' "$tmp/reference.json" 2> /dev/null && ! grep -q '"fallbacks"' "$tmp/paper.json"; then
  pass
else
  fail "fallbacks written only for a layer on the reference backend"
fi

docs=("$tmp/paper.json" "$tmp/faults_no_pv.json" "$tmp/dynamic.json" "$tmp/small_summary.json"
      "$tmp/small_trials.jsonl" "$tmp/detectors_summary.json" "$tmp/detectors_trials.jsonl"
      "$tmp/reference.json" "$tmp/backends_summary.json" "$tmp/backends_trials.jsonl"
      "$tmp/network.json" "$tmp/network_summary.json" "$tmp/network_trials.jsonl")
for f in "${docs[@]}"; do
  if [[ -s $f ]]; then
    run "valid_$(basename "$f")" "$py" "$validate" "$f"
  else
    fail "no document $f"
  fi
done
# Every trials line was checked, one by one.
for f in "$tmp/small_trials.jsonl" "$tmp/detectors_trials.jsonl" "$tmp/network_trials.jsonl"; do
  lines=$(grep -c . "$f" 2> /dev/null)
  if grep -q ": $lines valid usvdmpc.trial/2 lines" "$tmp/valid_$(basename "$f").stdout" 2> /dev/null; then
    pass
  else
    fail "$f: $lines lines, validator said: $(cat "$tmp/valid_$(basename "$f").stdout" 2> /dev/null)"
  fi
done

# --- mutated documents fail ---------------------------------------------------------------------
# mutate NAME SOURCE PYTHON-STATEMENT: writes $tmp/bad_NAME.(json|jsonl) from SOURCE with the
# statement applied to `doc` (for .jsonl: to the first line), and expects validation to fail
# with exit 2, one line on stderr that names the file and the given JSON path.
mutate() {
  local name=$1 source=$2 code=$3 where=$4
  local ext=${source##*.}
  local out=$tmp/bad_$name.$ext
  if ! "$py" - "$source" "$out" "$code" << 'PYEOF'
import json, sys
source, out, code = sys.argv[1:]
if source.endswith(".jsonl"):
    lines = open(source).read().splitlines()
    doc = json.loads(lines[0])
    exec(code)
    lines[0] = json.dumps(doc)
    open(out, "w").write("\n".join(lines) + "\n")
else:
    doc = json.load(open(source))
    exec(code)
    json.dump(doc, open(out, "w"))
PYEOF
  then
    fail "mutate $name: could not write the mutated document"
    return
  fi
  "$py" "$validate" "$out" > "$tmp/bad_$name.stdout" 2> "$tmp/bad_$name.stderr"
  local rc=$?
  if [[ $rc -ne 2 ]]; then fail "mutated $name: exit $rc, expected 2 (the schema accepted it)"; return; fi
  if grep -q Traceback "$tmp/bad_$name.stderr"; then fail "mutated $name: traceback"; return; fi
  if [[ $(wc -l < "$tmp/bad_$name.stderr") -ne 1 ]]; then fail "mutated $name: not one line: $(cat "$tmp/bad_$name.stderr")"; return; fi
  if ! grep -qF -- "bad_$name.$ext" "$tmp/bad_$name.stderr" || ! grep -qF -- ": $where" "$tmp/bad_$name.stderr"; then
    fail "mutated $name: the error does not name the file and '$where': $(cat "$tmp/bad_$name.stderr")"
    return
  fi
  pass
}

if [[ -s $tmp/faults_no_pv.json && -s $tmp/detectors_summary.json && -s $tmp/small_trials.jsonl ]]; then
  run_doc=$tmp/faults_no_pv.json
  summary=$tmp/detectors_summary.json
  trials=$tmp/small_trials.jsonl
  # Missing required keys.
  mutate run_no_metrics_success "$run_doc" 'del doc["metrics"]["success"]' "metrics"
  mutate run_no_lower_output "$run_doc" 'del doc["vessels"][0]["lower_output"]' "vessels[0]"
  mutate run_fault_no_late "$run_doc" 'del doc["metrics"]["faults"][0]["detected_late"]' "metrics.faults[0]"
  mutate summary_no_late "$summary" 'del doc["cells"][1]["detection"]["late"]' "cells[1].detection"
  mutate summary_no_complete "$summary" 'del doc["complete"]' "(document): 'complete'"
  mutate summary_roc_no_auc "$summary" 'del doc["roc"][0]["auc"]' "roc[0]"
  mutate trial_no_status "$trials" 'del doc["status"]' "(document): 'status' is a required property"
  # Wrong types and nullability.
  mutate run_dt_string "$run_doc" 'doc["dt"] = "2.0"' "dt"
  mutate run_success_null "$run_doc" 'doc["metrics"]["success"] = None' "metrics.success"
  mutate run_pose_short "$run_doc" 'doc["vessels"][2]["pose"][3] = [1.0, 2.0]' "vessels[2].pose[3]"
  mutate summary_rate_string "$summary" 'doc["cells"][0]["success"]["rate"] = "80%"' "cells[0].success.rate"
  mutate summary_rate_above_one "$summary" 'doc["cells"][0]["success"]["rate"] = 1.5' "cells[0].success.rate"
  mutate summary_trials_float "$summary" 'doc["cells"][0]["trials"] = 2.5' "cells[0].trials"
  mutate trial_metrics_null "$trials" 'doc["status"] = "completed"; doc["metrics"] = None' "metrics"
  # Enums.
  mutate run_event_type "$run_doc" 'doc["events"][0]["type"] = "fault_begin"' "events[0]"
  mutate run_algorithm "$run_doc" 'doc["scenario"]["algorithm"] = "dmpc"' "scenario.algorithm"
  mutate trial_status "$trials" 'doc["status"] = "done"' "status"
  mutate summary_detector "$summary" 'doc["cells"][0]["detector"] = "sigma"' "cells[0].detector"
  # Unknown keys where users read.
  mutate run_extra_metric "$run_doc" 'doc["metrics"]["detected"] = True' "metrics"
  mutate summary_extra_cell_key "$summary" 'doc["cells"][0]["success_rate"] = 0.5' "cells[0]"
  mutate summary_old_schema "$summary" 'doc["schema"] = "usvdmpc.summary/1"' "schema 'usvdmpc.summary/1'"
  # The network's counts and keys.
  if [[ -s $tmp/network.json && -s $tmp/network_summary.json ]]; then
    if "$py" -c 'import json, sys; d = json.load(open(sys.argv[1])); sys.exit(0 if "network" in d["metrics"] and any("sent_step" in r for v in d["vessels"] for s in v["residuals"] for r in s) else 1)' "$tmp/network.json"; then
      pass
    else
      fail "the network run has no metrics.network or no late residual"
    fi
    mutate run_network_extra "$tmp/network.json" 'doc["metrics"]["network"]["dropped"] = 1' "metrics.network"
    mutate run_latency_negative "$tmp/network.json" 'doc["scenario"]["network"]["latency"]["min"] = -1' \
      "scenario.network.latency.min"
    mutate summary_network_rate "$tmp/network_summary.json" \
      'c = [c for c in doc["cells"] if "network" in c][0]; c["network"]["lost_rate"] = 2' "cells["
  fi
  # The unmutated copies still pass (the mutation, not the copying, fails them).
  "$py" -c 'import json, sys; json.dump(json.load(open(sys.argv[1])), open(sys.argv[2], "w"))' \
    "$run_doc" "$tmp/copy.json"
  if "$py" "$validate" "$tmp/copy.json" > /dev/null 2>&1; then pass; else fail "a plain copy of $run_doc does not validate"; fi
fi

echo "schema_test: $passes checks passed, $failures failed"
[[ $failures -eq 0 ]]
