#!/usr/bin/env bash
# Sweeps at scale, as a user runs them: SIGINT, SIGTERM and kill -9 mid-sweep
# then --resume (the summary equals an uninterrupted run's), shards merged
# (== unsharded), MPI ranks (when built with MPI and mpirun is there),
# sequential stopping (the same for any thread count), CSV export, and every
# bad output refused with exit 2 before any trial runs.
#   bash tests/sweep_cli_test.sh CLI SOURCE_DIR
set -u
cli=$1
src=$2
py=/usr/bin/python3
tmp=$(mktemp -d)
trap 'kill $(jobs -p) 2> /dev/null; rm -rf "$tmp"' EXIT
failures=0
passes=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { passes=$((passes + 1)); }
check() { if eval "$2"; then pass; else fail "$1"; fi; }

# 4 cells x 400 trials of a short paper scenario (12 steps, N_p 3): a few
# seconds on two threads, long enough to be interrupted.
cat > "$tmp/sweep.json" << EOF
{"name": "interrupt", "scenario": {"name": "short", "steps": 12, "horizon": {"np": 3, "nc": 2}},
 "seed": 77, "trials": 400,
 "grid": {"pv.sigma": [0.3, 0.6],
          "faults": [[], [{"type": "bias", "link": [2, 4], "start": 5, "end": 9, "magnitude": 0.8}]]},
 "random": {"faults[0].start": {"uniform_int": [3, 6]}, "disturbance.gust.std": {"uniform": [0, 0.02]}}}
EOF
# same A B: the summaries agree once meta and every clock reading are removed.
same() {
  "$py" - "$1" "$2" << 'EOF'
import json, sys
def strip(s):
    s = json.load(open(s))
    s.pop("meta")
    for c in s["cells"]:
        c.pop("solve_time_us"); c.pop("cpu_time_us")
        st = c["state"]
        st.pop("timing")
        for layer in ("upper", "lower"):
            st["solver"][layer].pop("wall_us")
    return s
sys.exit(0 if strip(sys.argv[1]) == strip(sys.argv[2]) else 1)
EOF
}
complete() { "$py" -c 'import json,sys; sys.exit(0 if json.load(open(sys.argv[1]))["complete"] is True else 1)' "$1"; }
lines() { [[ -f $1 ]] && wc -l < "$1" || echo 0; }

"$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/ref.json" --trials-out "$tmp/ref.jsonl" > /dev/null
check "reference sweep" '[[ $? -eq 0 ]] && complete "$tmp/ref.json" && [[ $(lines "$tmp/ref.jsonl") -eq 1600 ]]'

# interrupt SIGNAL NAME: start a sweep, stop it with SIGNAL once 200 trials are
# on disk; leaves the exit status in $status.
interrupt() {
  local signal=$1 name=$2
  "$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/$name.json" \
    --trials-out "$tmp/$name.jsonl" > "$tmp/$name.log" 2>&1 &
  local pid=$!
  for _ in $(seq 1 400); do
    [[ $(lines "$tmp/$name.jsonl") -ge 200 ]] && break
    sleep 0.02
  done
  kill -"$signal" "$pid" 2> /dev/null
  wait "$pid"
  status=$?
}

for pair in INT:130 TERM:143; do
  signal=${pair%%:*} expected=${pair##*:} name=$(echo "${pair%%:*}" | tr A-Z a-z)
  interrupt "$signal" "$name"
  check "SIG$signal: exit $status, expected $expected" '[[ $status -eq $expected ]]'
  check "SIG$signal: summary written with complete false" \
    '[[ -f $tmp/$name.json ]] && ! complete "$tmp/$name.json"'
  check "SIG$signal: no temporary file left" '! ls "$tmp" | grep -q "\.tmp\."'
  kept=$(lines "$tmp/$name.jsonl")
  check "SIG$signal: only part of the sweep ran ($kept lines)" '[[ $kept -ge 200 && $kept -lt 1600 ]]'
  "$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/$name.json" \
    --trials-out "$tmp/$name.jsonl" --resume > "$tmp/$name.resume.log" 2>&1
  check "SIG$signal then --resume: exit 0" '[[ $? -eq 0 ]]'
  check "SIG$signal then --resume: summary equals the uninterrupted run" 'same "$tmp/ref.json" "$tmp/$name.json"'
  check "SIG$signal then --resume: trials.jsonl equals the uninterrupted run" \
    'cmp -s "$tmp/ref.jsonl" "$tmp/$name.jsonl"'
done

# kill -9: nothing is written at the end; the lines on disk (maybe a torn
# last one) are what a resume keeps.
interrupt KILL kill
complete_lines=$("$py" -c '
import json, sys
n = 0
for text in open(sys.argv[1], "rb").read().split(b"\n")[:-1]:
    try: json.loads(text); n += 1
    except ValueError: pass
print(n)' "$tmp/kill.jsonl")
echo "kill -9 after $complete_lines complete trial lines"
"$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/kill.json" \
  --trials-out "$tmp/kill.jsonl" --resume > "$tmp/kill.resume.log" 2>&1
check "kill -9 then --resume: exit 0" '[[ $? -eq 0 ]]'
check "kill -9 then --resume: summary equals the uninterrupted run" 'same "$tmp/ref.json" "$tmp/kill.json"'
check "kill -9 then --resume: trials.jsonl equals the uninterrupted run" 'cmp -s "$tmp/ref.jsonl" "$tmp/kill.jsonl"'
resumed=$("$py" -c 'import json,sys; print(json.load(open(sys.argv[1]))["meta"]["trials_resumed"])' "$tmp/kill.json")
check "kill -9: the resume kept the $complete_lines complete lines ($resumed)" '[[ $resumed -eq $complete_lines ]]'

# The summary names the malloc that timed it: jemalloc exactly when the CLI
# links it (CMakeLists.txt, USVDMPC_JEMALLOC).
allocator=$("$py" -c 'import json,sys; print(json.load(open(sys.argv[1]))["meta"]["allocator"])' "$tmp/kill.json")
if ldd "$cli" | grep -q libjemalloc; then linked=jemalloc; else linked=glibc; fi
check "meta.allocator is the linked malloc ($allocator, $linked)" '[[ $allocator == "$linked" ]]'

# The same, deterministically: the file ends in the middle of a line. The
# resume must cut those bytes before appending, or its first appended line
# is glued to them and lost from trials.jsonl.
head -n 3 "$tmp/ref.jsonl" > "$tmp/torn.jsonl"
sed -n 4p "$tmp/ref.jsonl" | head -c 200 >> "$tmp/torn.jsonl"
"$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/torn.json" \
  --trials-out "$tmp/torn.jsonl" --resume > /dev/null 2>&1
check "a torn last line then --resume: exit 0" '[[ $? -eq 0 ]]'
check "a torn last line then --resume: trials.jsonl equals the uninterrupted run" \
  'cmp -s "$tmp/ref.jsonl" "$tmp/torn.jsonl"'
check "a torn last line then --resume: summary equals the uninterrupted run" \
  'same "$tmp/ref.json" "$tmp/torn.json"'

# A complete line that is not JSON (damage from outside) is skipped with a
# warning; its trial runs again, so the result is still the uninterrupted one.
sed '2s/.*/{"cell": 0, "trial": not json/' "$tmp/ref.jsonl" > "$tmp/damaged.jsonl"
"$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --out "$tmp/damaged.json" \
  --trials-out "$tmp/damaged.jsonl" --resume > /dev/null 2> "$tmp/damaged.err"
check "a damaged line then --resume: a warning naming the file" \
  'grep -q "damaged.jsonl: 1 complete line(s) are not JSON trial lines" "$tmp/damaged.err"'
check "a damaged line then --resume: trials.jsonl equals the uninterrupted run" \
  'cmp -s "$tmp/ref.jsonl" "$tmp/damaged.jsonl"'
sed '2s/.*/not json/' "$tmp/ref.jsonl" > "$tmp/damaged2.jsonl"
"$cli" export "$tmp/damaged2.jsonl" --csv "$tmp/damaged2.csv" > /dev/null 2> "$tmp/export.err"
check "export of a damaged trials file: exit 0, a warning" \
  '[[ $? -eq 0 ]] && grep -q "1 complete line(s) are not JSON trial lines" "$tmp/export.err"'

# Resuming from another sweep's trials is refused.
sed 's/"seed": 77/"seed": 78/' "$tmp/sweep.json" > "$tmp/other.json"
cp "$tmp/ref.jsonl" "$tmp/other.jsonl"
"$cli" sweep "$tmp/other.json" --no-progress --out "$tmp/other_summary.json" --trials-out "$tmp/other.jsonl" \
  --resume > /dev/null 2> "$tmp/other.err"
check "resume from another sweep: exit 2 naming sweep_hash" '[[ $? -eq 2 ]] && grep -q sweep_hash "$tmp/other.err"'
check "resume from another sweep: its trials file untouched" 'cmp -s "$tmp/ref.jsonl" "$tmp/other.jsonl"'

# Shards and merge.
for k in 0 1 2; do
  "$cli" sweep "$tmp/sweep.json" --threads 2 --no-progress --shard $k/3 --out "$tmp/shard$k.json" \
    --trials-out "$tmp/shard$k.jsonl" > /dev/null
done
"$cli" merge "$tmp/shard0.json" "$tmp/shard1.json" "$tmp/shard2.json" --out "$tmp/merged.json" > /dev/null
check "3 shards merged: summary equals the unsharded run" 'same "$tmp/ref.json" "$tmp/merged.json" && complete "$tmp/merged.json"'
"$cli" merge "$tmp/shard2.jsonl" "$tmp/shard0.jsonl" "$tmp/shard1.jsonl" --out "$tmp/merged.jsonl" > /dev/null
check "3 shards merged: trials.jsonl equals the unsharded run" 'cmp -s "$tmp/ref.jsonl" "$tmp/merged.jsonl"'
"$cli" merge "$tmp/shard0.json" "$tmp/shard1.json" --out "$tmp/partial.json" > /dev/null
check "2 of 3 shards merged: complete false" '[[ $? -eq 0 ]] && ! complete "$tmp/partial.json"'
"$cli" merge "$tmp/shard0.json" "$tmp/shard0.json" --out "$tmp/x.json" > /dev/null 2>&1
check "the same shard twice: exit 2" '[[ $? -eq 2 && ! -e $tmp/x.json ]]'
"$cli" merge "$tmp/shard0.json" "$tmp/ref.json" --out "$tmp/x.json" > /dev/null 2>&1
check "a shard with the unsharded summary: exit 2" '[[ $? -eq 2 && ! -e $tmp/x.json ]]'
"$cli" sweep "$tmp/other.json" --trials 4 --no-progress --shard 1/3 --out "$tmp/other1.json" > /dev/null
"$cli" merge "$tmp/shard0.json" "$tmp/other1.json" --out "$tmp/x.json" > /dev/null 2> "$tmp/merge.err"
check "shards of different sweeps: exit 2 naming sweep_hash" \
  '[[ $? -eq 2 && ! -e $tmp/x.json ]] && grep -q sweep_hash "$tmp/merge.err"'

# MPI ranks: the same summary as one process.
if command -v mpirun > /dev/null && "$cli" sweep --help | grep -q -- --mpi && \
   ! "$cli" sweep "$tmp/sweep.json" --mpi --trials 1 --out "$tmp/probe.json" --no-progress 2>&1 | grep -q "without MPI"; then
  mpi=(mpirun --oversubscribe -np 2)
  [[ $(id -u) -eq 0 ]] && mpi+=(--allow-run-as-root)
  OMPI_MCA_btl_vader_single_copy_mechanism=none "${mpi[@]}" "$cli" sweep "$tmp/sweep.json" --mpi --threads 2 \
    --no-progress --out "$tmp/mpi.json" --trials-out "$tmp/mpi.jsonl" > "$tmp/mpi.log" 2>&1
  check "mpirun -np 2: exit 0 ($(tail -2 "$tmp/mpi.log" | tr '\n' ' '))" '[[ $? -eq 0 ]]'
  check "mpirun -np 2: summary equals one process" 'same "$tmp/ref.json" "$tmp/mpi.json"'
  check "mpirun -np 2: trials.jsonl equals one process" 'cmp -s "$tmp/ref.jsonl" "$tmp/mpi.jsonl"'
else
  echo "note: no MPI (mpirun or an MPI build): the MPI checks are skipped"
fi

# Sequential stopping: a cell stops once its success rate's interval is
# 0.25 wide, checked every 20 trials in index order: the same cells stop at
# the same trial on 1 and 2 threads.
"$py" -c '
import json, sys
s = json.load(open(sys.argv[1]))
s["stop"] = {"rate": "success", "ci_width": 0.25, "every": 20}
json.dump(s, open(sys.argv[2], "w"))' "$tmp/sweep.json" "$tmp/stop.json"
"$cli" sweep "$tmp/stop.json" --threads 1 --no-progress --out "$tmp/stop1.json" > /dev/null
"$cli" sweep "$tmp/stop.json" --threads 2 --no-progress --out "$tmp/stop2.json" > /dev/null
check "stopping rule: 1 and 2 threads agree" 'same "$tmp/stop1.json" "$tmp/stop2.json"'
check "stopping rule: cells stop early, on a multiple of 20, with the interval narrow enough" "$py" -c '
import json, sys
s = json.load(open(sys.argv[1]))
ok = True
for c in s["cells"]:
    lo, hi = c["success"]["ci95"]
    ok &= c["stopped_by_rule"] and c["trials"] < 400 and c["trials"] % 20 == 0 and hi - lo <= 0.25
sys.exit(0 if ok else 1)' "$tmp/stop1.json"

# CSV export, read as it is by pandas when it is installed.
"$cli" export "$tmp/ref.json" --csv "$tmp/cells.csv" > /dev/null && \
  "$cli" export "$tmp/ref.jsonl" --csv "$tmp/trials.csv" > /dev/null
check "export: exit 0" '[[ $? -eq 0 ]]'
if "$py" -c 'import pandas' 2> /dev/null; then
  check "export: pandas reads one row per cell and per trial" "$py" -c '
import sys, pandas
cells, trials = pandas.read_csv(sys.argv[1]), pandas.read_csv(sys.argv[2])
assert len(cells) == 4 and len(trials) == 1600, (len(cells), len(trials))
assert {"params.pv.sigma", "success.rate", "success.ci95_lo", "detection.late.rate"} <= set(cells.columns)
assert {"cell", "trial", "draws.faults[0].start", "metrics.success", "metrics.faults[0].onset"} <= set(trials.columns)
assert trials["metrics.success"].dtype == bool
assert abs(cells["success.rate"][0] - cells["success.count"][0] / cells["trials"][0]) < 1e-12' "$tmp/cells.csv" "$tmp/trials.csv"
else
  check "export: a header and one row per cell" '[[ $(wc -l < "$tmp/cells.csv") -eq 5 && $(wc -l < "$tmp/trials.csv") -eq 1601 ]]'
fi

# Bad outputs: exit 2 at once, nothing run or written. The base scenario of
# based.json is a file (a copy, so that nothing here can touch the sources).
mkdir "$tmp/dir"
cp "$src/experiments/paper.json" "$tmp/base.json"
"$py" -c '
import json, sys
s = json.load(open(sys.argv[1])); s["scenario"] = "base.json"
json.dump(s, open(sys.argv[2], "w"))' "$tmp/sweep.json" "$tmp/based.json"
base_sum=$(cksum < "$tmp/base.json")
sweep_sum=$(cksum < "$tmp/based.json")
for case in "--out $tmp/dir" "--out /proc/usvdmpc.json" "--out /dev/null" "--out $tmp/based.json" \
            "--out $tmp/s.json --trials-out $tmp/base.json" "--out $tmp/base.json" \
            "--out $tmp/s.json --trials-out $tmp/s.json" "--out $tmp/s.json --trials-out $tmp/../$(basename "$tmp")/s.json" \
            "--out $tmp/no/such/dir/s.json" "--out $tmp/s.json --trials-out $tmp/dir"; do
  rm -f "$tmp/s.json"
  # shellcheck disable=SC2086
  timeout 20 "$cli" sweep "$tmp/based.json" --trials 1000 --no-progress $case > /dev/null 2> "$tmp/bad.err"
  status=$?
  check "bad output ($case): exit $status, expected 2, nothing written: $(cat "$tmp/bad.err")" \
    '[[ $status -eq 2 && ! -e $tmp/s.json ]] && grep -q "error" "$tmp/bad.err"'
done
check "bad outputs left the inputs as they were" \
  '[[ $(cksum < "$tmp/base.json") == "$base_sum" && $(cksum < "$tmp/based.json") == "$sweep_sum" ]]'

echo "$passes passed, $failures failed"
[[ $failures -eq 0 ]]
