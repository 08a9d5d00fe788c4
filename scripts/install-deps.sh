#!/usr/bin/env bash
# Installs every Debian package the project needs; idempotent (installs only
# what is missing). Needs root (or sudo) when something is missing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build git pkg-config
  libceres-dev libeigen3-dev nlohmann-json3-dev libnlopt-cxx-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  python3-matplotlib python3-numpy python3-jsonschema python3-pandas
  # Optional parts, found at configure time; installed so that their tests run:
  # MPI ranks for sweeps (usvdmpc sweep --mpi).
  libopenmpi-dev openmpi-bin
  # The readers' libFuzzer target (tests/fuzz/, ctest -L fuzz).
  clang-14 libclang-rt-14-dev
  # The CLI's and benchmarks' allocator (bench/README.md, "Allocator").
  libjemalloc-dev
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
