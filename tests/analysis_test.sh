#!/usr/bin/env bash
# The analysis scripts as a user runs them: figures and a report from JSON the CLI writes, and a
# clear one-line error (exit 2, no traceback) for bad input.
#   bash tests/analysis_test.sh CLI SOURCE_DIR
set -u
cli=$1
src=$2
py=/usr/bin/python3
analysis=$src/analysis
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
passes=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { passes=$((passes + 1)); }

if [[ ! -x $py ]] || ! "$py" -c 'import matplotlib, numpy' 2> /dev/null; then
  echo "FAIL: $py with matplotlib and numpy is needed (scripts/install-deps.sh installs python3-matplotlib and python3-numpy)"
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

# expect_png FILE: exists, non-empty, starts with the 8-byte PNG signature.
expect_png() {
  local f=$1
  if [[ ! -s $f ]]; then fail "missing or empty figure $f"; return; fi
  local sig
  sig=$(head -c 8 "$f" | od -An -tx1 | tr -d ' \n')
  if [[ $sig != 89504e470d0a1a0a ]]; then fail "$f is not a PNG (signature $sig)"; return; fi
  pass
}

# expect_bad NAME CMD...: exit 2, exactly one line on stderr, no Python traceback.
expect_bad() {
  local name=$1
  shift
  "$@" > "$tmp/$name.stdout" 2> "$tmp/$name.stderr"
  local rc=$?
  local lines
  lines=$(wc -l < "$tmp/$name.stderr")
  if [[ $rc -ne 2 ]]; then fail "$name: exit $rc, expected 2"; sed 's/^/    /' "$tmp/$name.stderr" | tail -5; return; fi
  if grep -q Traceback "$tmp/$name.stderr"; then fail "$name: traceback on stderr"; return; fi
  if [[ $lines -ne 1 ]]; then fail "$name: $lines lines on stderr, expected one: $(cat "$tmp/$name.stderr")"; return; fi
  if ! grep -q "error" "$tmp/$name.stderr"; then fail "$name: no 'error' in: $(cat "$tmp/$name.stderr")"; return; fi
  pass
}

# --- every script answers --help -------------------------------------------------------------
for script in plot_run compare_algorithms plot_sweep report; do
  run "help_$script" "$py" "$analysis/$script.py" --help
done

# --- run files from the CLI: the paper fault scenario, three algorithms, 25 steps -------------
runs=$tmp/runs
mkdir -p "$runs"
for algorithm in dmpc_pv dmpc_no_pv decentralized; do
  run "cli_$algorithm" "$cli" run "$src/experiments/paper_faults.json" --set steps=25 \
    --set algorithm=$algorithm --out "$runs/paper_faults_$algorithm.json" --quiet
done

figs=$tmp/figs
# plot_run on the run without post-verification (the report below draws the dmpc_pv run).
if run plot_run "$py" "$analysis/plot_run.py" "$runs/paper_faults_dmpc_no_pv.json" --out-dir "$figs"; then
  for kind in trajectory formation_error upper_input lower_output lower_input; do
    expect_png "$figs/${kind}_paper_faults_dmpc_no_pv.png"
  done
  # It prints the figures it wrote, one per line.
  if [[ $(grep -c '\.png$' "$tmp/plot_run.stdout") -ge 5 ]]; then pass; else fail "plot_run printed $(cat "$tmp/plot_run.stdout")"; fi
fi
if run compare "$py" "$analysis/compare_algorithms.py" "$runs/paper_faults_decentralized.json" \
    "$runs/paper_faults_dmpc_pv.json" "$runs/paper_faults_dmpc_no_pv.json" --out-dir "$figs"; then
  expect_png "$figs/algorithms_paper_faults.png"
fi

# --- sweep summaries: from `usvdmpc sweep` when the CLI has it, else the synthetic fixture -----
# The CLI has `sweep` if `sweep --help` succeeds, or if its usage text names the command (a CLI
# without it answers "unknown command 'sweep'").
sweep_help=$("$cli" sweep --help 2>&1)
sweep_rc=$?
has_sweep=0
if [[ $sweep_rc -eq 0 ]]; then
  has_sweep=1
elif ! grep -qi "unknown command" <<< "$sweep_help" && grep -q "usvdmpc sweep" <<< "$sweep_help"; then
  has_sweep=1
fi
summary=$tmp/tiny_sweep_summary.json
trials=$tmp/tiny_sweep_trials.jsonl
det_summary=$tmp/detectors_summary.json
det_trials=$tmp/detectors_trials.jsonl
run fixture "$py" "$analysis/testdata/make_fixture.py" "$tmp/fixture"
if [[ $has_sweep -eq 1 ]]; then
  echo "analysis_test: using usvdmpc sweep"
  # Three swept keys, no fault-free twins (the ROC's false alarms come from the same cells).
  cat > "$tmp/tiny_sweep.json" << EOF
{
  "name": "tiny_sweep",
  "scenario": {"name": "tiny", "steps": 25,
               "faults": [{"type": "bias", "link": [2, 4], "start": 12, "end": 18,
                           "magnitude": 1.0, "direction": 1.5707963267948966}]},
  "seed": 11,
  "trials": 2,
  "grid": {"pv.sigma": [0.3, 0.8], "algorithm": ["dmpc_pv", "dmpc_no_pv"], "horizon.np": [5, 8]},
  "random": {"faults[0].start": {"uniform_int": [10, 13]}}
}
EOF
  run sweep "$cli" sweep "$tmp/tiny_sweep.json" --out "$summary" --trials-out "$trials" --threads 2 --no-progress
  # A list of grids: the threshold detector over σ beside CUSUM over its threshold, each with a
  # fault-free twin of every faulty cell, on a slow ramp (seen late by the threshold test).
  ramp='[{"type": "ramp", "link": [2, 4], "start": 12, "end": 22, "magnitude": 0.15, "direction": 1.5707963267948966}]'
  cat > "$tmp/detectors.json" << EOF
{
  "name": "detectors",
  "scenario": {"name": "detectors", "steps": 30},
  "seed": 5,
  "trials": 3,
  "grid": [
    {"pv.detector": ["threshold"], "pv.sigma": [0.2, 0.5, 1.0], "faults": [[], $ramp]},
    {"pv.detector": ["cusum"], "pv.cusum.threshold": [0.3, 0.5, 1.0], "faults": [[], $ramp]}
  ],
  "random": {"faults[0].start": {"uniform_int": [10, 14]}, "disturbance.gust.std": {"uniform": [0.0, 0.02]}}
}
EOF
  run sweep_detectors "$cli" sweep "$tmp/detectors.json" --out "$det_summary" --trials-out "$det_trials" \
    --threads 2 --no-progress
else
  echo "analysis_test: the CLI has no sweep command; using the synthetic summary fixture"
  cp "$tmp/fixture/summary_fixture.json" "$summary"
  cp "$tmp/fixture/trials_fixture.jsonl" "$trials"
fi

# The fixture loads as a summary/2 with its trials/2 (it is drawn only for a CLI without sweep).
run fixture_loads "$py" -c 'import sys; sys.path.insert(0, sys.argv[1]); import usvdmpc_io as io
io.load_summary(sys.argv[2]); io.load_trials(sys.argv[3])' "$analysis" "$tmp/fixture/summary_fixture.json" \
  "$tmp/fixture/trials_fixture.jsonl"

if [[ -s $summary ]]; then
  # Without --trials (per-cell percentiles only).
  if run plot_sweep_cells "$py" "$analysis/plot_sweep.py" "$summary" --out-dir "$tmp/sweep_figs" --name cells; then
    for kind in roc detection outcomes recovery solve_time_cdf solve_time_vs_horizon; do
      expect_png "$tmp/sweep_figs/${kind}_cells.png"
    done
    n=$(ls "$tmp/sweep_figs"/success_heatmap_cells_*.png 2> /dev/null | wc -l)
    if [[ $n -ge 3 ]]; then pass; else fail "expected 3 success heat maps (3 swept keys), got $n"; fi
  fi
  # A heat map never pools over a key that varies: the N_p × σ map of the tiny sweep has one
  # panel per algorithm, and each of its squares is one cell.
  if "$py" - "$analysis" "$summary" "$tmp/heat_check" > "$tmp/heat_check.txt" 2>&1 << 'PYEOF'
import os, sys
sys.path.insert(0, sys.argv[1])
import usvdmpc_io as io
import plot_sweep
summary = io.load_summary(sys.argv[2])
grid = plot_sweep.prepare(summary)
groups = grid.groups(grid.cells, ["algorithm"])
assert len(groups) == 2, groups
for fixed, sub in groups:
    for v in grid.values["horizon.np"]:
        for s in grid.values["pv.sigma"]:
            assert len(grid.where([("horizon.np", v), ("pv.sigma", s)], sub)) == 1
os.makedirs(sys.argv[3], exist_ok=True)
figures = plot_sweep.plot_success(grid, sys.argv[3], "check", [("horizon.np", "pv.sigma")])
print("\n".join(f.caption for f in figures))
# Many cells: the outcome rows continue on further pages rather than shrinking.
plot_sweep.ROWS_PER_PAGE = 3
pages = plot_sweep.plot_outcomes(grid, sys.argv[3], "paged")
assert [os.path.basename(f.path) for f in pages] == ["outcomes_paged.png", "outcomes_paged_2.png",
                                                     "outcomes_paged_3.png"], pages
PYEOF
  then
    if grep -q "one panel per combination of algorithm" "$tmp/heat_check.txt"; then pass; else fail "heat map caption: $(cat "$tmp/heat_check.txt")"; fi
  else
    fail "heat map faceting check: $(tail -3 "$tmp/heat_check.txt")"
  fi
fi
# --- the report: every figure linked, every link resolves --------------------------------------
report=$tmp/results/report.md
report_args=(--out "$report" --run "$runs/paper_faults_dmpc_pv.json"
             --compare "$runs/paper_faults_dmpc_pv.json" "$runs/paper_faults_decentralized.json"
             "$runs/paper_faults_dmpc_no_pv.json")
if [[ -s $summary ]]; then report_args+=(--summary "$summary" --trials "$trials"); fi
if [[ -s $det_summary ]]; then report_args+=(--summary "$det_summary" --trials "$det_trials"); fi
if run report "$py" "$analysis/report.py" "${report_args[@]}"; then
  if [[ -s $report ]]; then pass; else fail "no report at $report"; fi
  n=0
  for f in "$tmp/results/figures"/*.png; do
    expect_png "$f"
    n=$((n + 1))
    if ! grep -qF "](figures/$(basename "$f"))" "$report"; then fail "report does not link $(basename "$f")"; fi
  done
  if [[ $n -ge 10 ]]; then pass; else fail "report wrote only $n figures"; fi
  for kind in trajectory formation_error upper_input lower_output lower_input algorithms roc detection outcomes \
              solve_time success_heatmap recovery; do
    if ls "$tmp/results/figures/$kind"*.png > /dev/null 2>&1; then pass; else fail "report has no $kind figure"; fi
  done
  # Every relative link in the report points at an existing file.
  while IFS= read -r link; do
    if [[ -e "$tmp/results/$link" ]]; then pass; else fail "report links a missing file: $link"; fi
  done < <(grep -o '](\([^)#]*\))' "$report" | sed 's/^](//; s/)$//' | grep -v '^http' | sort -u)
  # The tables carry the /2 fields.
  for heading in "| success |" "| late detection |" "| excursion |" "| isolated |" "upper CPU p50/p95/p99" \
                 "upper preempted" "| late |" "| out of band (steps) |" "CPU p50 / p95 / max"; do
    if grep -qF -- "$heading" "$report"; then pass; else fail "report has no column '$heading'"; fi
  done
  if [[ -s $det_summary ]]; then
    for kind in roc detection outcomes detection_delay recovery formation_error; do
      expect_png "$tmp/results/figures/${kind}_detectors.png"
    done
    # Threshold and CUSUM side by side at the one setting both share.
    expect_png "$tmp/results/figures/success_heatmap_detectors_faults_pv.detector.png"
    # One ROC table per curve (tiny: threshold over σ per other params; detectors: threshold, CUSUM).
    n=$(grep -c '^\*ROC ' "$report")
    if [[ $n -ge 4 ]]; then pass; else fail "report has $n ROC tables, expected at least 4"; fi
    if grep -q '^| ≤ 1% |' "$report" && grep -q '^| ≤ 5% |' "$report"; then pass; else fail "report has no operating-point rows"; fi
    if grep -q 'false alarms from fault-free twin cells' "$report" && grep -q 'false alarms from the same cells' "$report"; then
      pass
    else
      fail "report does not say where the false alarms come from"
    fi
    if grep -q '(base)' "$report"; then pass; else fail "report does not mark base values of a list of grids"; fi
    if grep -q 'mean [0-9.]* \[' "$report"; then pass; else fail "report has no bootstrap interval of a delay"; fi
  fi
fi

# --- bad input: one line on stderr, exit 2, no traceback ---------------------------------------
printf '{"schema": "usvdmpc.run/2", "vessels": [' > "$tmp/malformed.json"
printf '{"schema": "usvdmpc.summary/2", "complete": true, "cells": []}\n' > "$tmp/summary_schema.json"
printf '{"schema": "usvdmpc.run/1", "scenario": {}, "dt": 2}\n' > "$tmp/wrong_version.json"
printf '{"schema": "usvdmpc.summary/1", "cells": [{"params": {}, "trials": 1}]}\n' > "$tmp/summary_v1.json"
printf '[1, 2, 3]\n' > "$tmp/array.json"
printf '{"schema": "usvdmpc.run/2", "scenario": {}, "dt": 2}\n' > "$tmp/incomplete.json"
printf '{"cell": 0}\nnot json\n' > "$tmp/bad_trials.jsonl"
printf '{"cell": 0, "trial": 0, "metrics": {}}\n' > "$tmp/trials_v1.jsonl"
expect_bad malformed_run "$py" "$analysis/plot_run.py" "$tmp/malformed.json" --out-dir "$tmp/bad"
expect_bad wrong_schema_run "$py" "$analysis/plot_run.py" "$tmp/summary_schema.json" --out-dir "$tmp/bad"
expect_bad wrong_version_run "$py" "$analysis/plot_run.py" "$tmp/wrong_version.json" --out-dir "$tmp/bad"
expect_bad array_run "$py" "$analysis/plot_run.py" "$tmp/array.json" --out-dir "$tmp/bad"
expect_bad incomplete_run "$py" "$analysis/plot_run.py" "$tmp/incomplete.json" --out-dir "$tmp/bad"
expect_bad missing_run "$py" "$analysis/plot_run.py" "$tmp/no_such_file.json" --out-dir "$tmp/bad"
expect_bad malformed_compare "$py" "$analysis/compare_algorithms.py" "$tmp/malformed.json" \
  "$runs/paper_faults_dmpc_pv.json" --out-dir "$tmp/bad"
expect_bad malformed_sweep "$py" "$analysis/plot_sweep.py" "$tmp/malformed.json" --out-dir "$tmp/bad"
expect_bad wrong_schema_sweep "$py" "$analysis/plot_sweep.py" "$runs/paper_faults_dmpc_pv.json" --out-dir "$tmp/bad"
expect_bad empty_sweep "$py" "$analysis/plot_sweep.py" "$tmp/summary_schema.json" --out-dir "$tmp/bad"
expect_bad summary_v1 "$py" "$analysis/plot_sweep.py" "$tmp/summary_v1.json" --out-dir "$tmp/bad"
if [[ -s $summary ]]; then
  expect_bad bad_trials "$py" "$analysis/plot_sweep.py" "$summary" --trials "$tmp/bad_trials.jsonl" --out-dir "$tmp/bad"
  expect_bad trials_v1 "$py" "$analysis/plot_sweep.py" "$summary" --trials "$tmp/trials_v1.jsonl" --out-dir "$tmp/bad"
  if [[ -s $det_trials ]]; then
    expect_bad foreign_trials "$py" "$analysis/plot_sweep.py" "$summary" --trials "$det_trials" --out-dir "$tmp/bad"
  fi
fi
expect_bad wrong_schema_report "$py" "$analysis/report.py" --out "$tmp/bad/report.md" --summary "$runs/paper_faults_dmpc_pv.json"
expect_bad malformed_report "$py" "$analysis/report.py" --out "$tmp/bad/report.md" --run "$tmp/malformed.json"
# The error names the file and what is wrong.
if grep -q "malformed.json: malformed JSON" "$tmp/malformed_run.stderr" &&
   grep -q "summary_schema.json: schema 'usvdmpc.summary/2', expected 'usvdmpc.run/2'" "$tmp/wrong_schema_run.stderr" &&
   grep -q "wrong_version.json: schema 'usvdmpc.run/1', expected 'usvdmpc.run/2'" "$tmp/wrong_version_run.stderr" &&
   grep -q "summary_v1.json: schema 'usvdmpc.summary/1', expected 'usvdmpc.summary/2'" "$tmp/summary_v1.stderr" &&
   grep -q "trials_v1.jsonl:1: no \"schema\" field, expected 'usvdmpc.trial/2'" "$tmp/trials_v1.stderr"; then
  pass
else
  fail "error messages do not name the file and the problem: $(cat "$tmp/malformed_run.stderr" "$tmp/wrong_schema_run.stderr")"
fi
if [[ ! -e $tmp/bad/report.md ]]; then pass; else fail "report written despite bad input"; fi

echo "analysis_test: $passes checks passed, $failures failed"
[[ $failures -eq 0 ]]
