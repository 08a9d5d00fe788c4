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

# An existing output file survives a failing run untouched.
echo keep > "$tmp/keep.json"
"$cli" run "$tmp/wrong_type.json" --out "$tmp/keep.json" 2> /dev/null
if [[ $(cat "$tmp/keep.json") == keep ]]; then pass; else fail "existing output overwritten"; fi

echo "$passes passed, $failures failed"
[[ $failures -eq 0 ]]
