#!/usr/bin/env bash
# Runs the readers' fuzz target (readers_fuzz.cc): first every input of
# tests/fuzz/regressions/ (each a past finding) once, then a fuzzing session
# of SECONDS seeded with experiments/*.json, tests/fuzz/seeds/ (a trials
# line) and the regressions. A crash, a sanitizer report or an exception
# other than InputError fails the test; the input is kept in
# ARTIFACT_DIR/crash-* and printed.
#   bash tests/fuzz/run_fuzz.sh FUZZER SOURCE_DIR ARTIFACT_DIR [SECONDS]
set -uo pipefail
fuzzer=$1
src=$2
artifacts=$3
seconds=${4:-60}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$artifacts" "$work/corpus"
[[ -x $fuzzer ]] || { echo "no fuzz target at $fuzzer"; exit 1; }

shopt -s nullglob
regressions=("$src"/tests/fuzz/regressions/*)
if ((${#regressions[@]})); then
  if ! "$fuzzer" -runs=1 "${regressions[@]}" > "$work/regressions.log" 2>&1; then
    tail -n 40 "$work/regressions.log"
    echo "FAIL: a regression input of tests/fuzz/regressions/ fails again"
    exit 1
  fi
  echo "regressions: ${#regressions[@]} inputs pass"
fi

cp "$src"/experiments/*.json "$src"/tests/fuzz/seeds/* "${regressions[@]}" "$work/corpus/"
"$fuzzer" "$work/corpus" -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2048 \
  -max_len=16384 -dict="$src/tests/fuzz/json.dict" -print_final_stats=1 \
  -artifact_prefix="$artifacts/" > "$work/fuzz.log" 2>&1
status=$?
grep -E '^#[0-9]+ +DONE|stat::number_of_executed_units|stat::peak_rss_mb|INFO: seed corpus' "$work/fuzz.log"
if ((status != 0)); then
  tail -n 60 "$work/fuzz.log"
  for crash in "$artifacts"/crash-* "$artifacts"/timeout-* "$artifacts"/oom-*; do
    echo "== $crash ($(wc -c < "$crash") bytes), first 400 bytes:"
    head -c 400 "$crash" | od -c | head -20
  done
  echo "FAIL: the fuzzer found an input (status $status); add it to tests/fuzz/regressions/ with a test"
  exit 1
fi
echo "fuzz_readers: no finding in ${seconds} s"
