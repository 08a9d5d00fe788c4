#!/usr/bin/env bash
# `usvdmpc search` as a user runs it: the result and the files beside it validate against
# analysis/schemas/, the worst case replays to its score (trials line and scenario file), the
# result does not depend on --threads, plot_search.py draws it, `validate` takes search files,
# and bad input is exit 2 with the file and the JSON path, nothing written.
#   bash tests/search_test.sh CLI SOURCE_DIR
set -u
cli=$1
src=$2
py=/usr/bin/python3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
passes=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { passes=$((passes + 1)); }

if [[ ! -x $cli ]]; then
  echo "FAIL: no usvdmpc CLI at $cli"
  exit 1
fi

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

# expect_bad NAME WHERE CMD...: exit 2, the message names WHERE (file and JSON path), and no
# file but the inputs appears in $tmp/out.
expect_bad() {
  local name=$1 where=$2
  shift 2
  rm -rf "$tmp/out" && mkdir -p "$tmp/out"
  "$@" > "$tmp/$name.stdout" 2> "$tmp/$name.stderr"
  local rc=$?
  if [[ $rc -ne 2 ]]; then fail "$name: exit $rc, expected 2: $(head -3 "$tmp/$name.stderr")"; return; fi
  if ! grep -qF -- "$where" "$tmp/$name.stderr"; then
    fail "$name: the message does not name '$where': $(cat "$tmp/$name.stderr")"
    return
  fi
  if [[ -n $(ls -A "$tmp/out") ]]; then fail "$name: wrote $(ls "$tmp/out")"; return; fi
  pass
}

# A cheap search: 20 steps, a ramp on one of two links, onset and magnitude searched.
cat > "$tmp/s.json" << 'EOF'
{
  "name": "cheap",
  "scenario": {"name": "cheap", "steps": 20,
               "faults": [{"type": "ramp", "link": [2, 4], "start": 8, "end": 20, "magnitude": 0.1}]},
  "box": {"faults[0].link": {"choice": [[2, 4], [3, 6]]},
          "faults[0].start": {"uniform_int": [8, 12]},
          "faults[0].magnitude": {"uniform": [0.0, 1.0]}},
  "objective": {"score": "stealth_margin", "sense": "minimize"},
  "budget": 40,
  "seed": 3
}
EOF

run help "$cli" search --help
if grep -q "usage: usvdmpc search" "$tmp/help.stdout"; then pass; else fail "search --help: $(cat "$tmp/help.stdout")"; fi
run validate "$cli" validate "$tmp/s.json"
if grep -q "valid search 'cheap'" "$tmp/validate.stdout"; then pass; else fail "validate: $(cat "$tmp/validate.stdout")"; fi
run validate_experiment "$cli" validate "$src/experiments/search_stealthy.json"

mkdir -p "$tmp/a" "$tmp/b"
if run search2 "$cli" search "$tmp/s.json" --out "$tmp/a/r.json" --threads 2 --no-progress; then
  for f in r.json r.history.jsonl r.worst.json r.worst_trial.jsonl; do
    if [[ -s $tmp/a/$f ]]; then pass; else fail "search wrote no $f"; fi
  done
  # The schemas hold (skipped without python3-jsonschema, which schema_test.sh demands).
  if "$py" -c 'import jsonschema' 2> /dev/null; then
    run schema "$py" "$src/analysis/validate_schema.py" "$tmp/a/r.json" "$tmp/a/r.history.jsonl" \
      "$tmp/a/r.worst_trial.jsonl"
    if grep -q "r.history.jsonl: 80 valid usvdmpc.search_history/1 lines" "$tmp/schema.stdout" 2> /dev/null; then
      pass
    else
      fail "history lines: $(cat "$tmp/schema.stdout")"
    fi
  fi
  # The worst case replays to its score: the trials line, and the scenario file (replication 0,
  # with the search's seed).
  score() { "$py" -c 'import json, sys; d = json.load(open(sys.argv[1])); print(repr(eval(sys.argv[2])))' "$@"; }
  want=$(score "$tmp/a/r.json" 'd["worst_case"]["trial_score"]')
  objective=$(score "$tmp/a/r.json" 'd["objective"]["score"]' | tr -d "'")
  run replay "$cli" run --replay "$tmp/a/r.worst_trial.jsonl:1" --out "$tmp/a/replay.json" --quiet
  got=$(score "$tmp/a/replay.json" "d['metrics']['scores']['$objective']")
  if [[ $got == "$want" ]]; then pass; else fail "run --replay gives $objective $got, the result says $want"; fi
  seed=$(score "$tmp/a/r.json" 'd["worst_case"]["seed"]')
  run rerun "$cli" run "$tmp/a/r.worst.json" --seed "$seed" --out "$tmp/a/rerun.json" --quiet
  got=$(score "$tmp/a/rerun.json" "d['metrics']['scores']['$objective']")
  if [[ $got == "$want" ]]; then pass; else fail "run r.worst.json gives $got, the result says $want"; fi
  if [[ $(score "$tmp/a/r.json" 'd["worst_case"]["reproduced"]') == True ]]; then pass; else fail "reproduced is not true"; fi
  # Every run document and trials line carries the scores.
  if [[ $(score "$tmp/a/replay.json" 'sorted(d["metrics"]["scores"])') == "['detection_delay', 'margin', 'stealth_margin']" ]]; then
    pass
  else
    fail "run/2 metrics.scores: $(score "$tmp/a/replay.json" 'd["metrics"].get("scores")')"
  fi
  # The same result on one thread (meta and wall times aside), the same history.
  if run search1 "$cli" search "$tmp/s.json" --out "$tmp/b/r.json" --threads 1 --no-progress; then
    if "$py" - "$tmp/a/r.json" "$tmp/b/r.json" << 'PYEOF'
import json, sys
docs = [json.load(open(f)) for f in sys.argv[1:]]
for d in docs:
    del d["meta"]
    for m in ("optimizer", "random"):
        del d[m]["wall_seconds"]
sys.exit(0 if docs[0] == docs[1] else 1)
PYEOF
    then pass; else fail "the result differs between --threads 2 and --threads 1"; fi
    if cmp -s "$tmp/a/r.history.jsonl" "$tmp/b/r.history.jsonl"; then pass; else fail "history differs between thread counts"; fi
    if cmp -s "$tmp/a/r.worst_trial.jsonl" "$tmp/b/r.worst_trial.jsonl"; then pass; else fail "trials line differs between thread counts"; fi
  fi
  # The figure.
  if "$py" -c 'import matplotlib, numpy' 2> /dev/null; then
    run plot "$py" "$src/analysis/plot_search.py" "$tmp/a/r.json" "$tmp/b/r.json" --out-dir "$tmp/figs" \
      --name cheap --labels two,one
    if [[ $(head -c 8 "$tmp/figs/search_cheap.png" 2> /dev/null | od -An -tx1 | tr -d ' \n') == 89504e470d0a1a0a ]]; then
      pass
    else
      fail "plot_search.py wrote no PNG"
    fi
    "$py" "$src/analysis/plot_search.py" "$tmp/a/replay.json" --out-dir "$tmp/figs" > /dev/null 2> "$tmp/plot_bad.stderr"
    rc=$?
    if [[ $rc -eq 2 && $(wc -l < "$tmp/plot_bad.stderr") -eq 1 ]] && grep -q "usvdmpc.search/1" "$tmp/plot_bad.stderr" &&
       ! grep -q Traceback "$tmp/plot_bad.stderr"; then
      pass
    else
      fail "plot_search.py on a run document: exit $rc, $(cat "$tmp/plot_bad.stderr")"
    fi
  fi
fi

# --set and --seed change the base scenario and the seed, and the result says so.
mkdir -p "$tmp/c"
if run search_set "$cli" search "$tmp/s.json" --out "$tmp/c/r.json" --set pv.sigma=0.3 --seed 11 --threads 2 --no-progress; then
  if "$py" - "$tmp/c/r.json" << 'PYEOF'
import json, sys
d = json.load(open(sys.argv[1]))
ok = (d["overrides"] == {"set": ["pv.sigma=0.3"], "seed": 11} and d["meta"]["seed"] == 11 and
      d["base_scenario"]["pv"]["sigma"] == 0.3 and d["search"]["seed"] == 3)
sys.exit(0 if ok else 1)
PYEOF
  then pass; else fail "--set/--seed not recorded in the result"; fi
fi

# --- bad input: exit 2 naming the file and the JSON path, nothing written -----------------------
bad() {  # bad NAME PYTHON-STATEMENT WHERE: a mutated copy of s.json must be refused naming WHERE
  local name=$1 code=$2 where=$3
  "$py" - "$tmp/s.json" "$tmp/bad_$name.json" "$code" << 'PYEOF'
import json, sys
doc = json.load(open(sys.argv[1]))
exec(sys.argv[3])
json.dump(doc, open(sys.argv[2], "w"))
PYEOF
  expect_bad "search_$name" "bad_$name.json: $where" "$cli" search "$tmp/bad_$name.json" --out "$tmp/out/r.json"
  expect_bad "validate_$name" "bad_$name.json: $where" "$cli" validate "$tmp/bad_$name.json"
}
bad unknown_key 'doc["trials"] = 10' "trials"
bad budget_type 'doc["budget"] = "40"' "budget"
bad normal 'doc["box"]["pv.sigma"] = {"normal": [0.5, 0.1]}' 'box["pv.sigma"].normal'
bad bound 'doc["box"]["faults[0].start"] = {"uniform_int": [-2, 12]}' 'box["faults[0].start"].uniform_int[0]'
bad path 'doc["box"]["faults[0].size"] = {"uniform": [0, 1]}' 'box["faults[0].size"]'
bad score 'doc["objective"]["score"] = "damage"' "objective.score"
bad algorithm 'doc["optimizer"] = {"local": "newton"}' "optimizer.local"
expect_bad bad_set "s.json: scenario: the base scenario (after --set pv.detector=cusumm)" \
  "$cli" search "$tmp/s.json" --set pv.detector=cusumm --out "$tmp/out/r.json"
expect_bad bad_seed "--seed takes" "$cli" search "$tmp/s.json" --seed -1 --out "$tmp/out/r.json"
# Outputs refused before any work.
expect_bad out_dash "--out needs a file name" "$cli" search "$tmp/s.json" --out -
expect_bad no_out "search needs --out" "$cli" search "$tmp/s.json"
cp "$tmp/s.json" "$tmp/out_in.json"
expect_bad out_is_input "out_in.json" "$cli" search "$tmp/out_in.json" --out "$tmp/out_in.json"
mkdir -p "$tmp/dir.worst.json"
expect_bad out_beside_is_dir "dir.worst.json" "$cli" search "$tmp/s.json" --out "$tmp/dir.json"

echo "search_test: $passes checks passed, $failures failed"
[[ $failures -eq 0 ]]
