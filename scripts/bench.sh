#!/usr/bin/env bash
# Builds usvdmpc_bench if needed, runs it, writes results/bench.json (Google
# Benchmark JSON, every repetition plus the mean/median/stddev/cv aggregates)
# and prints a table of the medians (bench/README.md explains it).
#
#   scripts/bench.sh [-b BUILD_DIR] [-f FILTER] [-r REPETITIONS] [-o OUT] [-- ARGS...]
#
# Defaults: build/ in the repository, every benchmark, 5 repetitions,
# results/bench.json. ARGS go to usvdmpc_bench as they are. Runnable from any
# directory. The machine should be otherwise idle: the script says so when it
# is not.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=$root/build
filter=.
repetitions=5
out=$root/results/bench.json
while (($#)); do
  case $1 in
    -b) build=$2; shift 2 ;;
    -f) filter=$2; shift 2 ;;
    -r) repetitions=$2; shift 2 ;;
    -o) out=$2; shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n 2,12p "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case $build in /*) ;; *) build=$PWD/$build ;; esac
case $out in /*) ;; *) out=$PWD/$out ;; esac

if [[ ! -f $build/CMakeCache.txt ]]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build" -j "$(nproc)" --target usvdmpc_bench

load=$(cut -d' ' -f1 /proc/loadavg)
if awk -v l="$load" 'BEGIN { exit !(l > 0.5) }'; then
  echo "bench.sh: load average $load: other jobs are running, timings will be noisy" >&2
fi
mkdir -p "$(dirname "$out")"
"$build/bin/usvdmpc_bench" \
  --benchmark_filter="$filter" \
  --benchmark_repetitions="$repetitions" \
  --benchmark_display_aggregates_only=true \
  --benchmark_out="$out" --benchmark_out_format=json "$@" >&2
python3 "$root/bench/bench_table.py" "$out"
