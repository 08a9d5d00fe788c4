#!/usr/bin/env bash
# The library as a user links it: `cmake --install` of this build into a
# temporary prefix (library, public headers, the exported usvdmpc::usvdmpc
# target with its config and version files, and the CLI), then the project
# in tests/consumer/ finds it with find_package(usvdmpc), builds and runs.
#   bash tests/consumer_test.sh CLI SOURCE_DIR BUILD_DIR
# USVDMPC_CONSUMER_FLAGS: extra compiler and linker flags for the consumer
# (the sanitizers, for a sanitizer build).
set -euo pipefail
src=$2
build=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
prefix=$tmp/prefix

cmake --install "$build" --prefix "$prefix" > "$tmp/install.log"
for f in include/usvdmpc/io/scenario_io.h include/usvdmpc/sim/simulation.h \
         lib/cmake/usvdmpc/usvdmpcConfig.cmake lib/cmake/usvdmpc/usvdmpcConfigVersion.cmake \
         lib/cmake/usvdmpc/usvdmpcTargets.cmake bin/usvdmpc; do
  [[ -e $prefix/$f ]] || { echo "FAIL: not installed: $f"; cat "$tmp/install.log"; exit 1; }
done
ls "$prefix"/lib*/libusvdmpc.* > /dev/null || { echo "FAIL: no library installed"; exit 1; }
# Nothing of the tests or benchmarks is installed.
if find "$prefix" -name '*testing*' -o -name '*bench*' | grep -q .; then
  echo "FAIL: test or benchmark files installed"; exit 1
fi
"$prefix/bin/usvdmpc" validate "$src/experiments/paper.json"

flags=${USVDMPC_CONSUMER_FLAGS:-}
# With NLopt and MPI found, the optional targets are there too (configure only).
cmake -S "$src/tests/consumer" -B "$tmp/build_all" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" \
  > "$tmp/configure_all.log" || { cat "$tmp/configure_all.log"; exit 1; }
grep -q "consumer: usvdmpc::search available" "$tmp/configure_all.log" \
  || { echo "FAIL: usvdmpc::search missing where NLopt is installed"; exit 1; }
# The consumer itself is built as on a machine without NLopt or MPI: both
# are hidden from find_package, and the core alone must configure and link.
cmake -S "$src/tests/consumer" -B "$tmp/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" \
  -DCMAKE_DISABLE_FIND_PACKAGE_NLopt=TRUE -DCMAKE_DISABLE_FIND_PACKAGE_MPI=TRUE \
  > "$tmp/configure.log" || { cat "$tmp/configure.log"; exit 1; }
grep "consumer: found usvdmpc" "$tmp/configure.log"
grep -q "consumer: usvdmpc::search not available" "$tmp/configure.log" \
  || { echo "FAIL: NLopt was not hidden from the consumer"; exit 1; }
cmake --build "$tmp/build" > "$tmp/build.log" || { cat "$tmp/build.log"; exit 1; }
"$tmp/build/consumer" "$src/experiments/paper.json" | tee "$tmp/consumer.log"
# Six bad upper-layer horizons (nc 0, 21, 25, -1; np < nc; np 0), each
# refused with std::invalid_argument naming the field.
rejected=$(grep -c '^consumer: rejected np=.* UpperLayerOptions\.n[pc] = ' "$tmp/consumer.log" || true)
[[ $rejected == 6 ]] || { echo "FAIL: $rejected of 6 bad horizons refused"; exit 1; }
grep -q '^consumer: sweep of 2 cells, 6 of 6 trials completed' "$tmp/consumer.log" \
  || { echo "FAIL: the consumer's sweep"; exit 1; }
# A version the installed package does not satisfy is refused.
mkdir "$tmp/too_new"
sed 's/usvdmpc 0.1 REQUIRED/usvdmpc 9.0 REQUIRED/' "$src/tests/consumer/CMakeLists.txt" \
  > "$tmp/too_new/CMakeLists.txt"
cp "$src/tests/consumer/consumer.cc" "$tmp/too_new/"
if cmake -S "$tmp/too_new" -B "$tmp/too_new/build" -DCMAKE_PREFIX_PATH="$prefix" > /dev/null 2>&1; then
  echo "FAIL: find_package(usvdmpc 9.0) accepted version 0.1"; exit 1
fi
echo "consumer_test: installed, found, built and ran"
