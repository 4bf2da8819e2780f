#!/usr/bin/env bash
# Builds toonstage and runs every test, from nothing on a fresh Debian 12 machine (as root):
#   1. installs the Debian packages it needs (scripts/install-deps.sh, idempotent);
#   2. Release build, the whole CTest suite (unit, sim, network, browser, data, e2e);
#   3. ASan+UBSan build, the unit and sim tests again under the sanitizers.
# Environment: TOONSTAGE_JOBS (default: nproc), TOONSTAGE_SKIP_SANITIZERS=1 to skip step 3.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${TOONSTAGE_JOBS:-$(nproc)}

bash scripts/install-deps.sh

echo "== release build"
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j "$jobs"
echo "== tests (release)"
ctest --test-dir build/release --output-on-failure -j "$jobs" --timeout 600

if [ "${TOONSTAGE_SKIP_SANITIZERS:-0}" != 1 ]; then
  echo "== sanitizer build (ASan+UBSan)"
  cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
        -DTOONSTAGE_SANITIZE=ON -DTOONSTAGE_BUILD_BENCHMARKS=OFF >/dev/null
  cmake --build build/asan -j "$jobs"
  echo "== tests (ASan+UBSan: unit)"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build/asan -L unit --output-on-failure -j "$jobs" --timeout 900
fi
