#!/usr/bin/env bash
# Every public header compiles included alone (it includes what it uses):
# each include/usvdmpc/<folder>/*.h, as the first and only include of a
# translation unit, with the flags a library user has (C++20, Eigen,
# nlohmann-json), syntax only.
#   tests/headers_test.sh CLI SOURCE_DIR BUILD_DIR
set -euo pipefail
src=$(cd "$2" && pwd)
cxx=${CXX:-c++}
eigen=$(pkg-config --cflags eigen3 2>/dev/null || echo -I/usr/include/eigen3)
export src cxx eigen
cd "$src/include"
headers=$(find usvdmpc -mindepth 2 -name '*.h' | sort)
count=$(echo "$headers" | wc -l)
failed=$(echo "$headers" | xargs -P 2 -I{} bash -c \
  'printf "#include \"%s\"\n" "$1" | "$cxx" -std=c++20 -fsyntax-only $eigen -I"$src/include" -x c++ - \
     2> /dev/null || echo "$1"' _ {})
if [[ -n $failed ]]; then
  echo "headers_test: these headers do not compile alone:"
  echo "$failed"
  exit 1
fi
echo "headers_test: $count public headers compile alone"
