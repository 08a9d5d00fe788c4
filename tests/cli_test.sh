#!/usr/bin/env bash
# The CLI as a user runs it: paper scenarios, overrides, and bad input
# (exit 2, a message naming the file and the JSON path, nothing written).
#   bash tests/cli_test.sh CLI SOURCE_DIR
set -u
cli=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
passes=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { passes=$((passes + 1)); }

# A good run writes a usvdmpc.run/2 document and exits 0.
if "$cli" run "$src/experiments/paper.json" --out "$tmp/run.json" --quiet; then
  if grep -q '"usvdmpc.run/2"' "$tmp/run.json"; then pass; else fail "run output lacks schema"; fi
else
  fail "paper run exited $?"
fi
if "$cli" validate "$src/experiments/paper_faults.json" > /dev/null; then pass; else fail "validate"; fi

# expect_bad NAME EXPECTED_PATH_TEXT FILE [ARGS...]: exit 2, the message names
# the file and the path, and --out is not written.
expect_bad() {
  local name=$1 path_text=$2 file=$3
  shift 3
  local out="$tmp/$name.out.json"
  "$cli" run "$file" --out "$out" "$@" > "$tmp/$name.stdout" 2> "$tmp/$name.stderr"
  local rc=$?
  if [[ $rc -ne 2 ]]; then fail "$name: exit $rc, expected 2"; return; fi
  if ! grep -qF -- "$path_text" "$tmp/$name.stderr"; then
    fail "$name: message lacks '$path_text': $(cat "$tmp/$name.stderr")"; return
  fi
  if [[ -e $out ]] || ls "$tmp" | grep -q "$name.out.json.tmp"; then
    fail "$name: output written despite the error"; return
  fi
  pass
}

printf '{"steps": 10,' > "$tmp/malformed.json"
expect_bad malformed "malformed.json" "$tmp/malformed.json"
echo '{"steps": "ten"}' > "$tmp/wrong_type.json"
expect_bad wrong_type "wrong_type.json: steps" "$tmp/wrong_type.json"
echo '{"pv": {"sigma": -0.5}}' > "$tmp/negative_sigma.json"
expect_bad negative_sigma "negative_sigma.json: pv.sigma" "$tmp/negative_sigma.json"
echo '{"pv": {"sigmaa": 0.5}}' > "$tmp/unknown_key.json"
expect_bad unknown_key "unknown_key.json: pv.sigmaa" "$tmp/unknown_key.json"
echo '{"faults": [{"type": "bias", "link": [2, 6], "start": 3, "end": 9, "magnitude": 1}]}' \
  > "$tmp/no_link.json"
expect_bad no_link "no_link.json: faults[0].link" "$tmp/no_link.json"
echo '{"topology": {"edges": [[1,2],[1,3],[2,4],[2,5],[3,5]], "backups": {"4": [5]}}}' \
  > "$tmp/cut_off.json"
expect_bad cut_off "cut_off.json: topology" "$tmp/cut_off.json"
expect_bad missing_file "does_not_exist.json" "$tmp/does_not_exist.json"
expect_bad bad_set "pv.sigma" "$src/experiments/paper.json" --set pv.sigma=-1
expect_bad unknown_set "pv.nope" "$src/experiments/paper.json" --set pv.nope=1
expect_bad bad_safety "paper.json: success.safety_distance" "$src/experiments/paper.json" \
  --set success.safety_distance=-0.5
expect_bad bad_fail_on_collision "paper.json: success.fail_on_collision" \
  "$src/experiments/paper.json" --set success.fail_on_collision=1
# Mixed fleets: a vessel in two classes, presets of two length units.
expect_bad class_overlap "paper.json: vessels[1].ids" "$src/experiments/paper.json" \
  --set 'vessels=[{"ids": [2, 3]}, {"ids": {"from": 3}}]'
expect_bad class_unit "paper.json: vessels[0].vessel" "$src/experiments/paper.json" \
  --set 'vessels=[{"ids": [1], "vessel": "cybership2"}]'
# Network conditions: the path of the bad key, exit 2 (experiments/README.md).
expect_bad latency_range "paper.json: network.latency.max" "$src/experiments/paper.json" \
  --set 'network.latency={"min": 3, "max": 1}'
expect_bad latency_type "paper.json: network.latency.fixed" "$src/experiments/paper.json" \
  --set 'network.latency.fixed=1.5'
expect_bad latency_exclusive "paper.json: network.latency.min" "$src/experiments/paper.json" \
  --set 'network.latency={"fixed": 2, "min": 1}'
expect_bad burst_p "paper.json: network.burst.p" "$src/experiments/paper.json" \
  --set network.burst.p=1.5
expect_bad burst_unknown "network.burst.q" "$src/experiments/paper.json" \
  --set network.burst.q=0.5
expect_bad out_of_order "paper.json: network.out_of_order" "$src/experiments/paper.json" \
  --set 'network.out_of_order="later"'
expect_bad link_latency "paper.json: network.links[0].latency.min" \
  "$src/experiments/paper.json" --set 'network.links=[{"link": [2, 4], "latency": {"min": -1}}]'

# An existing output file survives a failing run untouched.
echo keep > "$tmp/keep.json"
"$cli" run "$tmp/wrong_type.json" --out "$tmp/keep.json" 2> /dev/null
if [[ $(cat "$tmp/keep.json") == keep ]]; then pass; else fail "existing output overwritten"; fi

check() { if eval "$2"; then pass; else fail "$1"; fi; }
py=/usr/bin/python3

# --help on every command: usage on standard output, exit 0.
for command in "" run sweep merge export validate; do
  # shellcheck disable=SC2086
  "$cli" $command --help > "$tmp/help.out" 2> "$tmp/help.err"
  rc=$?
  check "usvdmpc $command --help: exit $rc, usage on stdout" \
    '[[ $rc -eq 0 ]] && grep -q "usage: usvdmpc" "$tmp/help.out" && [[ ! -s $tmp/help.err ]]'
done
"$cli" run "$src/experiments/paper.json" -h > "$tmp/help.out" 2>&1
rc=$?
check "run SCENARIO -h: help, nothing run" '[[ $rc -eq 0 ]] && grep -q "usage: usvdmpc run" "$tmp/help.out"'
rm -f "$tmp/help.out" "$tmp/help.err"

# Outputs are only ever regular files the tool creates or replaces, checked
# before any work: never an input (by path or by inode), another output, a
# directory, a device or an unwritable place. Each case: exit 2, a message,
# the inputs untouched, nothing written.
cp "$src/experiments/paper.json" "$tmp/s.json"
ln "$tmp/s.json" "$tmp/hard_link.json"
mkdir "$tmp/outdir"
echo '{"scenario": "s.json", "seed": 1, "trials": 2, "grid": {"pv.sigma": [0.3, 0.6]}}' > "$tmp/w.json"
"$cli" sweep "$tmp/w.json" --no-progress --out "$tmp/w_summary.json" --trials-out "$tmp/t.jsonl" > /dev/null
rc=$?
check "the sweep for the replay cases ran" '[[ $rc -eq 0 && $(wc -l < "$tmp/t.jsonl") -eq 4 ]]'
sums() { cksum "$tmp/s.json" "$tmp/w.json" "$tmp/t.jsonl" "$tmp/w_summary.json"; }
before=$(sums)
# expect_refused NAME ARGS...: exit 2 with a message (an error or the usage),
# nothing new in $tmp.
expect_refused() {
  local name=$1
  shift
  local listing
  listing=$(ls -A "$tmp")
  timeout 20 "$cli" "$@" > "$tmp/refused.out" 2> "$tmp/refused.err"
  local rc=$?
  local message
  message=$(head -c 300 "$tmp/refused.err")
  rm -f "$tmp/refused.out" "$tmp/refused.err"
  if [[ $rc -ne 2 ]]; then fail "$name: exit $rc, expected 2: $message"; return; fi
  if [[ $message != usvdmpc:* ]]; then fail "$name: no message: $message"; return; fi
  if [[ $(ls -A "$tmp") != "$listing" ]]; then fail "$name: something was written"; return; fi
  pass
}
expect_refused "run --out its input" run "$tmp/s.json" --out "$tmp/s.json"
expect_refused "run --out a hard link to its input" run "$tmp/s.json" --out "$tmp/hard_link.json"
expect_refused "run --out its input by another path" run "$tmp/s.json" --out "$tmp/outdir/../s.json"
expect_refused "run --out a directory" run "$tmp/s.json" --out "$tmp/outdir"
expect_refused "run --out in a missing folder" run "$tmp/s.json" --out "$tmp/no/such/run.json"
expect_refused "run --out an unwritable place" run "$tmp/s.json" --out /proc/usvdmpc_run.json
expect_refused "run --out /dev/null (a device)" run "$tmp/s.json" --out /dev/null
expect_refused "run --replay --out the trials file" run --replay "$tmp/t.jsonl:1" --out "$tmp/t.jsonl"
expect_refused "run --replay --out a directory" run --replay "$tmp/t.jsonl:1" --out "$tmp/outdir"
expect_refused "sweep --out the sweep file" sweep "$tmp/w.json" --no-progress --out "$tmp/w.json"
expect_refused "sweep --out its base scenario" sweep "$tmp/w.json" --no-progress --out "$tmp/s.json"
expect_refused "sweep --trials-out the sweep file" \
  sweep "$tmp/w.json" --no-progress --out "$tmp/x.json" --trials-out "$tmp/w.json"
expect_refused "sweep --out x --trials-out x" \
  sweep "$tmp/w.json" --no-progress --out "$tmp/x.json" --trials-out "$tmp/x.json"
expect_refused "merge --out an input" merge "$tmp/w_summary.json" --out "$tmp/w_summary.json"
expect_refused "export --csv its input" export "$tmp/t.jsonl" --csv "$tmp/t.jsonl"
if [[ $(id -u) -eq 0 ]] && mknod "$tmp/device" c 1 3 2> /dev/null; then
  expect_refused "run --out a device node" run "$tmp/s.json" --out "$tmp/device"
  expect_refused "sweep --trials-out a device node" \
    sweep "$tmp/w.json" --no-progress --out "$tmp/x.json" --trials-out "$tmp/device"
  check "the device node is still a device" '[[ -c $tmp/device ]]'
  rm -f "$tmp/device"
else
  echo "note: not root (or no mknod): the device-node cases are skipped"
fi
check "no refused case touched an input" '[[ $(sums) == "$before" ]]'

# --seed: a non-negative integer below 2^64, recorded in the run document
# with the trial index; --trials above the caps is bad input.
expect_refused "--seed -1" run "$tmp/s.json" --seed -1
expect_refused "--seed 2^64" run "$tmp/s.json" --seed 18446744073709551616
expect_refused "--trials 1000000000" sweep "$tmp/w.json" --no-progress --trials 1000000000 --out "$tmp/x.json"
"$cli" run "$tmp/s.json" --seed 18446744073709551615 --set steps=2 --out "$tmp/seeded.json" --quiet
check "the run document records seed and trial" "$py"' -c "
import json, sys
d = json.load(open(sys.argv[1]))
sys.exit(0 if d[\"seed\"] == 18446744073709551615 and d[\"trial\"] == 0 else 1)" "$tmp/seeded.json"'
rm -f "$tmp/seeded.json"

# expect_input_error NAME TEXT ARGS...: exit 2 within 20 s and the message
# has TEXT.
expect_input_error() {
  local name=$1 text=$2
  shift 2
  timeout 20 "$cli" "$@" > /dev/null 2> "$tmp/input.err"
  local rc=$?
  local message
  message=$(head -c 400 "$tmp/input.err")
  rm -f "$tmp/input.err"
  if [[ $rc -ne 2 ]]; then fail "$name: exit $rc, expected 2: $message"; return; fi
  if [[ $message != *"$text"* ]]; then fail "$name: message lacks '$text': $message"; return; fi
  pass
}

# Deep nesting (150,000 nested lists): exit 2 naming the file, no crash, in
# a scenario given with --set, a sweep's description, a trials line, and a
# --set value (60,000 levels: an argument is at most 128 KB).
nest() { "$py" -c 'import sys; n = int(sys.argv[1]); sys.stdout.write("[" * n + "]" * n)' "$1"; }
printf '{"name": %s}' "$(nest 150000)" > "$tmp/deep.json"
printf '{"scenario": "s.json", "seed": 1, "trials": 1, "description": %s}' "$(nest 150000)" \
  > "$tmp/deep_sweep.json"
printf '{"schema": "usvdmpc.trial/2", "seed": 1, "trial": 0, "scenario": {"name": %s}}\n' \
  "$(nest 150000)" > "$tmp/deep.jsonl"
deep="lists and objects nested deeper than 64 levels"
expect_input_error "deep scenario" "deep.json: $deep (line 1, byte 73)" run "$tmp/deep.json" --quiet
expect_input_error "deep scenario with --set" "deep.json: $deep" run "$tmp/deep.json" --set name=x --quiet
expect_input_error "deep scenario, validate" "deep.json: $deep" validate "$tmp/deep.json"
expect_input_error "deep sweep description" "deep_sweep.json: $deep" \
  sweep "$tmp/deep_sweep.json" --out "$tmp/x.json" --no-progress
expect_input_error "deep sweep, validate" "deep_sweep.json: $deep" validate "$tmp/deep_sweep.json"
expect_input_error "deep trials line" "deep.jsonl:1: $deep" run --replay "$tmp/deep.jsonl:1" --quiet
expect_input_error "deep --set value" "--set: name: the value has $deep" \
  run "$tmp/s.json" --quiet --set "name=$(nest 60000)"
expect_input_error "--replay with a deep --set value" "--set: name: the value has $deep" \
  run --replay "$tmp/t.jsonl:1" --quiet --set "name=$(nest 60000)"
rm -f "$tmp/deep.json" "$tmp/deep_sweep.json" "$tmp/deep.jsonl"

# Numbers out of double's range: exit 2 with the file, the JSON path, the
# line and the byte.
printf '{"steps": 3,\n "dt": 1e999}' > "$tmp/huge.json"
range="is out of double's range"
expect_input_error "1e999 in a scenario" "huge.json: dt: the number 1e999 $range (line 2, byte 21)" \
  run "$tmp/huge.json" --quiet
expect_input_error "1e999 in a scenario, validate" "huge.json: dt: the number 1e999 $range" validate "$tmp/huge.json"
printf '{"scenario": "s.json", "seed": 1, "trials": 1,\n "grid": {"pv.sigma": [0.5, -1e400]}}' \
  > "$tmp/huge_sweep.json"
expect_input_error "1e999 in a sweep" "huge_sweep.json: grid.pv.sigma[1]: the number -1e400 $range (line 2" \
  sweep "$tmp/huge_sweep.json" --out "$tmp/x.json" --no-progress
head -1 "$tmp/t.jsonl" | sed 's/^{/{"x": 1e999, /' > "$tmp/huge.jsonl"
expect_input_error "1e999 in a trials line" "huge.jsonl:1: x: the number 1e999 $range (line 1, byte" \
  run --replay "$tmp/huge.jsonl:1" --quiet
expect_input_error "1e999 in --set" "--set: dt: the number 1e999 $range" run "$tmp/s.json" --quiet --set dt=1e999
rm -f "$tmp/huge.json" "$tmp/huge_sweep.json" "$tmp/huge.jsonl"

# integrator_dt that would overflow the plant's step count (1e-10) or take
# minutes per step (1e-7): refused at once by run and validate, the cap named.
for h in 1e-10 1e-7; do
  printf '{"steps": 3, "integrator_dt": %s}' "$h" > "$tmp/fine.json"
  expect_input_error "integrator_dt $h" \
    "fine.json: integrator_dt: must be at least dt / lower.substeps / 100000 = 2e-05" run "$tmp/fine.json" --quiet
  expect_input_error "integrator_dt $h, validate" "the cap of 100000 RK4 steps per lower-layer period" \
    validate "$tmp/fine.json"
done
rm -f "$tmp/fine.json"

# Limits a user means, the cap named: 50 vessels with N_p 20, N_c 19 pass;
# 100000 steps, N_p 50, and 64 vessels for 10000 steps at N_p 30 do not.
fleet() {  # fleet VESSELS STEPS NP NC: a scenario on standard output
  "$py" -c '
import json, sys
n, steps, np_, nc = map(int, sys.argv[1:])
offsets = [[0, 0]] + [[-(1 + i // 8), (i % 8) - 3.5] for i in range(n - 1)]
edges = [[1, i] for i in range(2, min(n, 8) + 1)] + [[i - 7, i] for i in range(9, n + 1)]
print(json.dumps({"steps": steps, "horizon": {"np": np_, "nc": nc}, "formation": {"offsets": offsets},
                  "initial": {"poses": [[2 + x, 8 + y, 0.5] for x, y in offsets]},
                  "topology": {"edges": edges, "backups": {}}}))' "$@"
}
fleet 50 1000 20 19 > "$tmp/fleet.json"
"$cli" validate "$tmp/fleet.json" > /dev/null
rc=$?
check "50 vessels, 1000 steps, N_p 20, N_c 19: valid" '[[ $rc -eq 0 ]]'
fleet 64 5 50 20 > "$tmp/fleet.json"
expect_input_error "N_p 50" "horizon.np: must be at most 30 (the cap on horizon.np" validate "$tmp/fleet.json"
fleet 64 10000 30 20 > "$tmp/fleet.json"
expect_input_error "a trial of hours" "is above the cap of 1e+10 per trial" validate "$tmp/fleet.json"
expect_input_error "100000 steps" "steps: must be at most 10000 (the cap on steps" \
  run "$tmp/s.json" --set steps=100000 --quiet
rm -f "$tmp/fleet.json"

# The largest accepted windows (INT_MAX) run and give sane metrics; under
# the sanitizers an overflow would abort the run.
"$cli" run "$tmp/s.json" --quiet --set steps=6 --set success.recover_within=2147483647 \
  --set success.hold=2147483647 --set success.settle_within=2147483647 \
  --set 'faults=[{"type": "bias", "link": [2, 4], "start": 2, "end": 2147483647, "magnitude": 1}]' \
  --out "$tmp/int_max.json"
rc=$?
check "INT_MAX windows: exit $rc, metrics written" "[[ $rc -eq 0 ]] && $py"' -c "
import json, sys
m = json.load(open(sys.argv[1]))[\"metrics\"]
f = m[\"faults\"][0]
sys.exit(0 if f[\"out_of_band_steps\"] >= 0 and f[\"out_of_band_steps\"] <= 4 else 1)" "$tmp/int_max.json"'
rm -f "$tmp/int_max.json"

# Invalid UTF-8 in --set: refused before running, nothing written.
expect_refused "--set name=\\xff" run "$tmp/s.json" --set name=$'\xff' --out "$tmp/x.json"
expect_input_error "--set name=\\xff names the byte" "--set: the argument is not valid UTF-8 (byte 6)" \
  run "$tmp/s.json" --set name=$'\xff'

# A 200 KB unknown key (100 KB in an argument, which is at most 128 KB), a
# long --set path or option: exit 2, the echo cut.
"$py" -c 'import json, sys; json.dump({"k" * 200000: 1}, open(sys.argv[1], "w"))' "$tmp/long_key.json"
long=$("$py" -c 'print("k" * 100000)')
for args in "validate $tmp/long_key.json" "run $tmp/s.json --set $long=1" "run $tmp/s.json --$long"; do
  # shellcheck disable=SC2086
  "$cli" $args > /dev/null 2> "$tmp/long.err"
  rc=$?
  bytes=$(wc -c < "$tmp/long.err")
  check "a long key in '${args:0:24}...': exit $rc, expected 2, the message cut ($bytes bytes)" \
    '[[ $rc -eq 2 && $bytes -lt 2000 ]] && grep -q "more bytes" "$tmp/long.err"'
done
rm -f "$tmp/long_key.json" "$tmp/long.err"

# Ceres fails on these solves (non-finite residuals): each is counted and
# recorded as an event, and glog prints neither its "Logging before
# InitGoogleLogging()" lines nor Ceres' warnings about them.
"$cli" run "$tmp/s.json" --set steps=3 --set reference.speed=1e200 --out "$tmp/fail.json" \
  > /dev/null 2> "$tmp/fail.err"
check "failing solves: the run finishes" '[[ -f $tmp/fail.json ]]'
check "failing solves: solver_failure events" 'grep -q solver_failure "$tmp/fail.json"'
# (the scenario's own warning about the unreachable speed is expected)
check "failing solves: nothing from glog or Ceres on stderr: $(head -c 300 "$tmp/fail.err")" \
  '! grep -v "^usvdmpc: warning: " "$tmp/fail.err" | grep -q .'
check "failing solves: the speed warning names its key" 'grep -q "reference.speed" "$tmp/fail.err"'

# A reference that overflows diverges at once: counted as diverged, never a
# success, and the text says so without printing NaN statistics.
"$cli" run "$tmp/s.json" --set steps=3 --set reference.speed=1e308 --out "$tmp/nan.json" \
  > "$tmp/nan.out" 2> /dev/null
check "non-finite reference: diverged, not a success" \
  'grep -q "DIVERGED" "$tmp/nan.out" && grep -q "success no" "$tmp/nan.out"'
check "non-finite reference: no NaN solve statistics: $(grep layer "$tmp/nan.out" | head -c 200)" \
  '! grep "layer:" "$tmp/nan.out" | grep -q nan'

# Collisions: vessels 1 and 5 of the paper start at the same point (SPEC D13),
# so the run's minimum separation is 0 at step 0 between them; with
# fail_on_collision and a safety distance the converged run is no success.
"$cli" run "$src/experiments/paper.json" --set steps=25 --set success.safety_distance=0.5 \
  --out "$tmp/sep.json" --quiet
check "collisions: minimum separation 0 between vessels 1 and 5 at step 0, a success" \
  "$py -c 'import json,sys; m=json.load(open(sys.argv[1]))[\"metrics\"]; s=m[\"separation\"]
sys.exit(not (s[\"min_distance\"]==0 and s[\"vessels\"]==[1,5] and s[\"step\"]==0 and
  s[\"collision\"] and s[\"steps_below_safety\"]>=1 and m[\"success\"]))' \"\$tmp/sep.json\""
"$cli" run "$src/experiments/paper.json" --set steps=25 --set success.safety_distance=0.5 \
  --set success.fail_on_collision=true --out "$tmp/sep_fail.json" --quiet
check "collisions: fail_on_collision makes the collided run no success" \
  "$py -c 'import json,sys; sys.exit(json.load(open(sys.argv[1]))[\"metrics\"][\"success\"])' \
  \"\$tmp/sep_fail.json\""

echo "$passes passed, $failures failed"
[[ $failures -eq 0 ]]
