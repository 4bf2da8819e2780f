#!/usr/bin/env bash
# Builds toonstage (Release) and runs the daemon on the simulated stage, from nothing on a fresh
# Debian 12 machine (as root). Prints the monitor URL; Ctrl-C or SIGTERM stops it cleanly.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${TOONSTAGE_JOBS:-$(nproc)}
bash scripts/install-deps.sh
cmake -S . -B build/demo -G Ninja -DCMAKE_BUILD_TYPE=Release -DTOONSTAGE_BUILD_TESTS=OFF \
      -DTOONSTAGE_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build/demo -j "$jobs" --target toonstaged toonstage
exec build/demo/firmware-host/daemon/toonstaged --config config/sim-stage.yaml "$@"
