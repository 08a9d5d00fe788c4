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
for script in plot_run compare_algorithms plot_sweep report compare_cells; do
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
# The detector sweep with its trials, the tiny sweep without (per-cell percentiles only; --trials
# are matched to --summary in order).
if [[ -s $det_summary ]]; then
  report_args+=(--summary "$det_summary" --trials "$det_trials")
  [[ -s $summary ]] && report_args+=(--summary "$summary")
elif [[ -s $summary ]]; then
  report_args+=(--summary "$summary" --trials "$trials")
fi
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
  for heading in "| success |" "| late detection |" "| excursion |" "| isolated |" "CPU per step p50/p95/p99" \
                 "| preempted |" "| late |" "| out of band (steps) |" "wall p50 / p95 / p99 / max"; do
    if grep -qF -- "$heading" "$report"; then pass; else fail "report has no column '$heading'"; fi
  done
  if [[ -s $summary ]]; then
    for kind in roc detection outcomes recovery solve_time_cdf solve_time_vs_horizon; do
      expect_png "$tmp/results/figures/${kind}_tiny_sweep.png"
    done
    n=$(ls "$tmp/results/figures"/success_heatmap_tiny_sweep_*.png 2> /dev/null | wc -l)
    if [[ $n -ge 3 ]]; then pass; else fail "expected 3 success heat maps (3 swept keys), got $n"; fi
  fi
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
# Documents of different length units in one report: each labelled in its own (the paper's L,
# CyberShip II's metres), never the last one loaded.
if run cli_cs2 "$cli" run "$src/experiments/cybership2_faults.json" --set steps=30 --quiet \
    --out "$runs/cybership2_faults.json" &&
   run units_report "$py" "$analysis/report.py" --out "$tmp/units/report.md" \
    --run "$runs/paper_faults_dmpc_pv.json" --run "$runs/cybership2_faults.json"; then
  paper_line=$(grep -m1 '^- paper_faults,' "$tmp/units/report.md")
  cs2_line=$(grep -m1 '^- cybership2_faults,' "$tmp/units/report.md")
  if [[ $paper_line == *" L"* && $paper_line != *" m."* && $paper_line != *" m,"* ]]; then pass
  else fail "paper run not in L: $paper_line"; fi
  if [[ $cs2_line == *" m"* && $cs2_line != *" L."* && $cs2_line != *" L,"* ]]; then pass
  else fail "CyberShip II run not in m: $cs2_line"; fi
  if grep -q 'σ = 0.2 m' "$tmp/units/report.md" && grep -q 'σ = 0.5 L' "$tmp/units/report.md"; then pass
  else fail "σ not labelled per run: $(grep -o 'σ = [^ ]* [A-Za-z]*' "$tmp/units/report.md" | sort -u | tr '\n' ' ')"; fi
fi
expect_bad wrong_schema_report "$py" "$analysis/report.py" --out "$tmp/bad/report.md" --summary "$runs/paper_faults_dmpc_pv.json"
expect_bad malformed_report "$py" "$analysis/report.py" --out "$tmp/bad/report.md" --run "$tmp/malformed.json"
# --- paired comparisons on hand-made trials whose answers are known ------------------------------
# Cells 0 (σ = 0.3) and 1 (σ = 0.8), 12 trials. Success: trials 0–9 succeed in A only (10
# discordant pairs, all one way: p = 2·0.5^10), 10–11 in both. Detection: 6 faults in A only, 1 in
# B only (p = 2·(1 + 7)/2^7 = 0.125). Peak error: B = A + 0.5 in every trial. Delay: where both
# detect (trials 7–11), B is 2 steps later.
"$py" - "$tmp/paired.jsonl" << 'PYEOF'
import json, sys
def metrics(success, detected, delay, peak):
    return {"converged_step": 5, "final_formation_error": 0.01, "peak_formation_error": peak,
            "rms_formation_error": 0.02, "excursions": [], "longest_excursion": 0, "unrecovered": False,
            "false_alarms": 0, "isolated_vessels": 0, "diverged": False, "success": success,
            "post_verification": True,
            "faults": [{"detected": detected, "detection_delay": delay if detected else None,
                        "detected_late": False, "late_after_end": None, "onset": None, "recovery_steps": 0,
                        "out_of_band_steps": 0, "peak_formation_error": 0.05}]}
lines = []
for cell, sigma in ((0, 0.3), (1, 0.8)):
    for k in range(12):
        a = cell == 0
        success = True if k >= 10 else a
        detected = (a if k <= 5 else (not a) if k == 6 else True)
        delay = 0 if a else 2
        peak = 0.1 * k + (0.0 if a else 0.5)
        lines.append({"schema": "usvdmpc.trial/2", "sweep": None, "sweep_hash": "0123456789abcdef",
                      "cell": cell, "params": {"pv.sigma": sigma, "algorithm": "dmpc_pv"}, "trial": k, "seed": 1,
                      "draws": {}, "status": "completed", "metrics": metrics(success, detected, delay, peak),
                      "solver": {"upper": {"solves": 1, "iterations": 1, "failures": 0, "not_converged": 0},
                                 "lower": {"solves": 1, "iterations": 1, "failures": 0, "not_converged": 0}},
                      "scenario": {}})
open(sys.argv[1], "w").write("".join(json.dumps(l) + "\n" for l in lines))
PYEOF
run help_compare_cells "$py" "$analysis/compare_cells.py" --help
if run paired "$py" "$analysis/compare_cells.py" "$tmp/paired.jsonl" --cells pv.sigma=0.3 pv.sigma=0.8 \
    --out-dir "$tmp/paired"; then
  expect_png "$tmp/paired/paired_0_vs_1.png"
  if "$py" - "$tmp/paired/paired_0_vs_1.json" > "$tmp/paired_check.txt" 2>&1 << 'PYEOF'
import json, sys
r = json.load(open(sys.argv[1]))
s, d = r["success"], r["detection"]
assert r["paired_trials"] == 12, r["paired_trials"]
assert (s["a_only"], s["b_only"], s["both"], s["neither"]) == (10, 0, 2, 0), s
assert s["p_value"] == 2 * 0.5 ** 10, s["p_value"]
assert (d["a_only"], d["b_only"]) == (6, 1) and abs(d["p_value"] - 0.125) < 1e-15, d
peak = r["differences"]["peak_formation_error"]
assert peak["pairs"] == 12 and abs(peak["mean_difference"] - 0.5) < 1e-12, peak
assert abs(peak["ci95"][0] - 0.5) < 1e-12 and abs(peak["ci95"][1] - 0.5) < 1e-12, peak
delay = r["differences"]["detection_delay"]
assert delay["pairs"] == 5 and delay["mean_difference"] == 2 and delay["ci95"] == [2.0, 2.0], delay
assert r["false_alarm"]["discordant"] == 0 and r["false_alarm"]["p_value"] == 1.0, r["false_alarm"]
print("ok")
PYEOF
  then pass; else fail "paired comparison: $(tail -3 "$tmp/paired_check.txt")"; fi
  if grep -q "McNemar exact p = 0.00195" "$tmp/paired.stdout"; then pass; else fail "compare_cells table: $(head -5 "$tmp/paired.stdout")"; fi
fi
# Cells by index give the same numbers; the bootstrap is seeded (same interval twice).
if run paired_index "$py" "$analysis/compare_cells.py" "$tmp/paired.jsonl" --cells 0 1; then
  if diff <(grep -v '^[AB] = ' "$tmp/paired.stdout" | grep -v '^/') <(grep -v '^[AB] = ' "$tmp/paired_index.stdout") > /dev/null; then
    pass
  else
    fail "compare_cells: cells by index and by params differ"
  fi
fi
# A paired bootstrap on the real tiny sweep: Algorithm 1 against Algorithm 3, one comparison per
# σ and N_p.
if [[ -s $trials && $has_sweep -eq 1 ]]; then
  if run paired_sweep "$py" "$analysis/compare_cells.py" "$trials" --cells algorithm=dmpc_pv algorithm=dmpc_no_pv; then
    n=$(grep -c '^A = ' "$tmp/paired_sweep.stdout")
    if [[ $n -eq 4 ]]; then pass; else fail "compare_cells on the tiny sweep: $n comparisons, expected 4"; fi
  fi
  if grep -q '^\*\*Paired comparisons\*\*' "$report"; then pass; else fail "report has no paired comparison"; fi
fi
expect_bad paired_unknown_key "$py" "$analysis/compare_cells.py" "$tmp/paired.jsonl" --cells horizon.np=5 pv.sigma=0.8
expect_bad paired_no_cell "$py" "$analysis/compare_cells.py" "$tmp/paired.jsonl" --cells 0 7
expect_bad paired_bad_file "$py" "$analysis/compare_cells.py" "$tmp/bad_trials.jsonl" --cells 0 1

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
