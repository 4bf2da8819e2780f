#!/usr/bin/env bash
# Builds toonstage and runs every test, from nothing on a fresh Debian 12 machine (as root):
#   1. installs the Debian packages it needs (scripts/install-deps.sh, idempotent);
#   2. Release build, the whole CTest suite (unit, sim, network, browser, data, e2e), then the
#      90 s soak of the daemon with faults injected (scripts/soak.sh);
#   3. ASan+UBSan build, the unit tests of the parsers and numeric core under the sanitizers;
#   4. (hardening) ThreadSanitizer: the threaded unit/sim tests of the drivers, simulator and
#      renderer in every run (build/tsan); opt-in, TOONSTAGE_TSAN=1, also the daemon, monitor and
#      e2e tests with a TSan toonstaged (build/tsan-e2e: the whole host does not fit the
#      40-minute CI budget on 2 cores beside the others). Then a 20 s libFuzzer smoke of every
#      fuzz target (scripts/fuzz.sh, clang build in build/fuzz).
# Environment: TOONSTAGE_JOBS (default: nproc), TOONSTAGE_SKIP_SANITIZERS=1 to skip step 3,
# TOONSTAGE_SKIP_TSAN=1 to skip the every-run TSan tests, TOONSTAGE_TSAN=1 to add the e2e ones,
# TOONSTAGE_SKIP_FUZZ=1 to skip the fuzz smoke, TOONSTAGE_SKIP_SOAK=1.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${TOONSTAGE_JOBS:-$(nproc)}

bash scripts/install-deps.sh

echo "== release build"
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j "$jobs"
echo "== tests (release)"
ctest --test-dir build/release --output-on-failure -j "$jobs" --timeout 600
if [ "${TOONSTAGE_SKIP_SOAK:-0}" != 1 ]; then
  # 60 s of the release daemon on the simulated stage with every fault kind injected.
  echo "== soak (90 s, release build)"
  bash scripts/soak.sh -t 90 -b build/release
fi

if [ "${TOONSTAGE_SKIP_SANITIZERS:-0}" != 1 ]; then
  # The unit tests of the parsers and the numeric core (BVH, C3D, marker sets, filter, stretch
  # solver, synchroniser and clock fit, hub protocol codec). An ASan build of the whole tree took
  # about 20 s per translation unit here, far past the CI budget; TOONSTAGE_ASAN_ALL=1 builds and
  # runs every unit test instead.
  asan_targets=(toonstage_motion_tests toonstage_filter_tests toonstage_stretch_tests
                toonstage_stage_tests toonstage_drivers_tests)
  [ "${TOONSTAGE_ASAN_ALL:-0}" = 1 ] && asan_targets=(all)
  echo "== sanitizer build (ASan+UBSan: ${asan_targets[*]})"
  cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DTOONSTAGE_SANITIZE=ON \
        -DTOONSTAGE_BUILD_BENCHMARKS=OFF >/dev/null
  cmake --build build/asan -j "$jobs" --target "${asan_targets[@]}"
  echo "== tests (ASan+UBSan: unit)"
  # Test binaries not built in this configuration leave a *_NOT_BUILT placeholder: excluded.
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build/asan -L unit -E '_NOT_BUILT' --output-on-failure -j "$jobs" --timeout 900
fi

# --- hardening (issue 8): TSan and the fuzz smoke. Owner: hardening.
# ThreadSanitizer on two schedules (docs/performance.md, Sanitizers: what each costs).
#  - every run, build/tsan: the threaded tests whose libraries are small: the GL lock and
#    llvmpipe (render concurrency), the hub emulator and marker playback threads, the sim and
#    V4L2 camera threads, the sync line, the surface playback, the synchroniser.
#  - opt-in, TOONSTAGE_TSAN=1, build/tsan-e2e: the daemon's (recorder, queues), the monitor's and
#    the e2e tests with a TSan toonstaged. They link the whole host library: that build alone is
#    past the CI budget on 2 cores beside the others.
# Separate trees, so neither schedule runs test binaries the other left behind. A listed target
# this configuration does not define (a driver built without its library) is left out, and the
# _NOT_BUILT placeholders of tests whose binaries are not built are excluded.
# A report is a bug until a comment in tests/tsan.supp says why it is not (only uninstrumented
# libraries are listed there); second_deadlock_stack=1 is needed by its MCJIT entry.
# TOONSTAGE_E2E_NO_TIMING: the e2e tests look for races here, not for real-time figures
# (TSAN_OPTIONS reaches the toonstaged they start).
# Not TSan tests: the layering and install checks (run by the release suite) and latency.smoke
# (a timing benchmark whose tools are not built here). Three V4L2 tests count exact drops and
# sequence gaps of a fake device streaming in real time: under TSan's slowdown the reader falls
# behind and they fail on counts, with no report (their threads still run in the other V4L2 tests).
# Likewise the e2e CMU-clip equivalence test needs every pose from the clip's first frame: a TSan
# daemon has streamed some before the slowed client reads (397 of 484, first missing 0).
tsan_step() {  # tsan_step BUILD_DIR TARGET...
  local dir=$1 t have targets=() skip='_NOT_BUILT|^latency[.]smoke$|^layering[.]|^install[.]'
  skip+='|^V4l2Camera[.](CountsDriverDrops|TreatsEnodev)|StreamsFramesInOrderWithBothTimestamps/v4l2'
  skip+='|^E2E[.]TheDaemonOnACmuClipGivesWhatTheCliWrites$'
  shift
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTOONSTAGE_TSAN=ON \
        -DTOONSTAGE_BUILD_BENCHMARKS=OFF >/dev/null
  have=$(cmake --build "$dir" --target help | sed -n 's/^\([A-Za-z0-9_]*\): .*/\1/p')
  for t in "$@"; do
    if grep -qx "$t" <<<"$have"; then targets+=("$t"); fi
  done
  echo "== ThreadSanitizer build ($dir: ${targets[*]})"
  cmake --build "$dir" -j "$jobs" --target "${targets[@]}"
  echo "== tests (TSan, $dir)"
  TOONSTAGE_E2E_NO_TIMING=1 \
  TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/tsan.supp" \
    ctest --test-dir "$dir" -L 'unit|sim|network' \
          -E "$skip" \
          --output-on-failure -j "$jobs" --timeout 900
}
if [ "${TOONSTAGE_SKIP_TSAN:-0}" != 1 ]; then
  tsan_step build/tsan toonstage_render_concurrency_tests toonstage_sim_tests \
            toonstage_drivers_tests toonstage_marker_contract_tests \
            toonstage_camera_contract_tests toonstage_sync_tests \
            toonstage_surface_source_tests toonstage_stage_tests
fi
if [ "${TOONSTAGE_TSAN:-0}" = 1 ]; then
  tsan_step build/tsan-e2e toonstage_daemon_tests toonstage_monitor_tests toonstage_e2e_tests
fi
if [ "${TOONSTAGE_SKIP_FUZZ:-0}" != 1 ]; then
  echo "== fuzz smoke (20 s per target)"
  # A fixed seed: the same mutation sequence every run (see scripts/fuzz.sh -s).
  TOONSTAGE_JOBS=$jobs bash scripts/fuzz.sh -t 20 -s 1 -b build/fuzz
fi
