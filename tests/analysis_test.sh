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
if run plot_run "$py" "$analysis/plot_run.py" "$runs/paper_faults_dmpc_pv.json" \
    "$runs/paper_faults_dmpc_no_pv.json" --out-dir "$figs"; then
  for kind in trajectory formation_error upper_input lower_output lower_input; do
    for algorithm in dmpc_pv dmpc_no_pv; do
      expect_png "$figs/${kind}_paper_faults_$algorithm.png"
    done
  done
  expect_png "$figs/residuals_paper_faults_dmpc_pv.png"
  # It prints the figures it wrote, one per line.
  if [[ $(grep -c '\.png$' "$tmp/plot_run.stdout") -ge 10 ]]; then pass; else fail "plot_run printed $(cat "$tmp/plot_run.stdout")"; fi
fi
if run compare "$py" "$analysis/compare_algorithms.py" "$runs/paper_faults_decentralized.json" \
    "$runs/paper_faults_dmpc_pv.json" "$runs/paper_faults_dmpc_no_pv.json" --out-dir "$figs"; then
  expect_png "$figs/algorithms_paper_faults.png"
fi

# --- a sweep summary: from `usvdmpc sweep` when the CLI has it, else the synthetic fixture ----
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
if [[ $has_sweep -eq 1 ]]; then
  echo "analysis_test: using usvdmpc sweep"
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
  sweep_name=tiny_sweep
else
  echo "analysis_test: the CLI has no sweep command; using the synthetic summary fixture"
  run fixture "$py" "$analysis/testdata/make_fixture.py" "$tmp"
  mv "$tmp/summary_fixture.json" "$summary"
  mv "$tmp/trials_fixture.jsonl" "$trials"
  sweep_name=tiny_sweep
fi

if [[ -s $summary ]]; then
  if run plot_sweep "$py" "$analysis/plot_sweep.py" "$summary" --trials "$trials" --out-dir "$tmp/sweep_figs"; then
    expect_png "$tmp/sweep_figs/roc_$sweep_name.png"
    expect_png "$tmp/sweep_figs/solve_time_cdf_$sweep_name.png"
    expect_png "$tmp/sweep_figs/solve_time_vs_horizon_$sweep_name.png"
    expect_png "$tmp/sweep_figs/recovery_$sweep_name.png"
    n=$(ls "$tmp/sweep_figs"/success_heatmap_"$sweep_name"_*.png 2> /dev/null | wc -l)
    if [[ $n -ge 3 ]]; then pass; else fail "expected 3 success heat maps (3 swept keys), got $n"; fi
    for f in "$tmp/sweep_figs"/*.png; do expect_png "$f"; done
  fi
  # Without --trials too (per-cell percentiles only).
  run plot_sweep_cells "$py" "$analysis/plot_sweep.py" "$summary" --out-dir "$tmp/sweep_figs2" --name cells
  expect_png "$tmp/sweep_figs2/roc_cells.png"
fi

# --- the report: every figure linked, every link resolves --------------------------------------
report=$tmp/results/report.md
report_args=(--out "$report" --run "$runs/paper_faults_dmpc_pv.json"
             --compare "$runs/paper_faults_dmpc_pv.json" "$runs/paper_faults_decentralized.json"
             "$runs/paper_faults_dmpc_no_pv.json")
if [[ -s $summary ]]; then report_args+=(--summary "$summary" --trials "$trials"); fi
if run report "$py" "$analysis/report.py" "${report_args[@]}"; then
  if [[ -s $report ]]; then pass; else fail "no report at $report"; fi
  n=0
  for f in "$tmp/results/figures"/*.png; do
    expect_png "$f"
    n=$((n + 1))
    if ! grep -qF "](figures/$(basename "$f"))" "$report"; then fail "report does not link $(basename "$f")"; fi
  done
  if [[ $n -ge 10 ]]; then pass; else fail "report wrote only $n figures"; fi
  for kind in trajectory formation_error upper_input lower_output lower_input algorithms roc solve_time success_heatmap recovery; do
    if ls "$tmp/results/figures/$kind"*.png > /dev/null 2>&1; then pass; else fail "report has no $kind figure"; fi
  done
  # Every relative link in the report points at an existing file.
  while IFS= read -r link; do
    if [[ -e "$tmp/results/$link" ]]; then pass; else fail "report links a missing file: $link"; fi
  done < <(grep -o '](\([^)#]*\))' "$report" | sed 's/^](//; s/)$//' | grep -v '^http' | sort -u)
  if grep -q "| success \[95% CI\] |" "$report" || [[ ! -s $summary ]]; then pass; else fail "report has no sweep table"; fi
fi

# --- bad input: one line on stderr, exit 2, no traceback ---------------------------------------
printf '{"schema": "usvdmpc.run/1", "vessels": [' > "$tmp/malformed.json"
printf '{"schema": "usvdmpc.summary/1", "cells": []}\n' > "$tmp/summary_schema.json"
printf '{"schema": "usvdmpc.run/2"}\n' > "$tmp/wrong_version.json"
printf '[1, 2, 3]\n' > "$tmp/array.json"
printf '{"schema": "usvdmpc.run/1", "scenario": {}, "dt": 2}\n' > "$tmp/incomplete.json"
printf '{"cell": 0}\nnot json\n' > "$tmp/bad_trials.jsonl"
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
if [[ -s $summary ]]; then
  expect_bad bad_trials "$py" "$analysis/plot_sweep.py" "$summary" --trials "$tmp/bad_trials.jsonl" --out-dir "$tmp/bad"
fi
expect_bad wrong_schema_report "$py" "$analysis/report.py" --out "$tmp/bad/report.md" --summary "$runs/paper_faults_dmpc_pv.json"
expect_bad malformed_report "$py" "$analysis/report.py" --out "$tmp/bad/report.md" --run "$tmp/malformed.json"
# The error names the file and what is wrong.
if grep -q "malformed.json: malformed JSON" "$tmp/malformed_run.stderr" &&
   grep -q "schema 'usvdmpc.summary/1', expected 'usvdmpc.run/1'" "$tmp/wrong_schema_run.stderr"; then
  pass
else
  fail "error messages do not name the file and the problem: $(cat "$tmp/malformed_run.stderr" "$tmp/wrong_schema_run.stderr")"
fi
if [[ ! -e $tmp/bad/report.md ]]; then pass; else fail "report written despite bad input"; fi

echo "analysis_test: $passes checks passed, $failures failed"
[[ $failures -eq 0 ]]
