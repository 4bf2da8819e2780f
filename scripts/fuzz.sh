#!/usr/bin/env bash
# Runs the libFuzzer targets of tests/fuzz, one after the other, each for a set time.
#
#   scripts/fuzz.sh [-t SECONDS] [-b BUILD_DIR] [-s SEED] [--save] [TARGET...]
#
#   -t SECONDS   time per target (default $TOONSTAGE_FUZZ_TIME or 300; scripts/test.sh uses 20)
#   -s SEED      libFuzzer's random seed (default 0 = a new one each run). scripts/test.sh fixes
#                it, so the smoke in CI replays the mutation sequence a longer run with the same
#                seed has already explored, and a red CI is a regression, not a lottery ticket.
#   -b DIR       the clang build (default build-fuzz; configured and built here when needed:
#                every fuzz target, or only the TARGETs named)
#   --save       copy every crash/timeout/oom input into tests/fuzz/regressions/<target>/
#   TARGET       bvh c3d c3d_params hub config api_json (default: every target the build has)
#
# Seed corpora are made here, every run, under BUILD_DIR/fuzz-seeds/<target>/ from the
# project's own inputs (tests/fuzz/seeds, tests/fuzz/regressions, the minimised corpora of
# tests/fuzz/corpus, config/*.yaml, the hub golden capture) and the real files of tests/data
# ($TOONSTAGE_SHARED_DATA overrides), read in place (c3d_params: their parameter sections cut
# out). What the fuzzer learns accumulates in BUILD_DIR/fuzz-corpus/<target>/ across runs.
#
# Memory: every target runs under -rss_limit_mb (default 2048; c3d_params 256 with a small ASan
# quarantine: the C3D parameter walk must stay within a small multiple of its input) and
# -malloc_limit_mb.
#
# Exit status 1 when any target found a problem; the reproducer is named in the summary
# (replay: BUILD_DIR/tests/fuzz/fuzz_<target> FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

seconds=${TOONSTAGE_FUZZ_TIME:-300}
seed=0
build=build-fuzz
save=0
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    -t) seconds=$2; shift 2 ;;
    -b) build=$2; shift 2 ;;
    -s) seed=$2; shift 2 ;;
    --save) save=1; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | grep '^#'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
shared=${TOONSTAGE_SHARED_DATA:-$root/tests/data}

# --- build (clang: libFuzzer ships with Debian's clang, libclang-rt-14-dev)
if [ ! -f "$build/build.ninja" ]; then
  echo "== configuring $build (clang, libFuzzer + ASan + UBSan)"
  # Warnings are not errors here: this build exists to run the fuzzers, and gcc's -Werror
  # build (scripts/test.sh) already holds the line; clang-only warnings would only block it.
  CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DTOONSTAGE_FUZZ=ON -DTOONSTAGE_BUILD_TESTS=OFF -DTOONSTAGE_BUILD_BENCHMARKS=OFF \
    -DTOONSTAGE_WERROR=OFF >/dev/null
fi
echo "== building fuzz targets in $build"
build_targets=(fuzz_all)  # only the named ones when some are named
if [ ${#targets[@]} -gt 0 ]; then
  build_targets=()
  for t in "${targets[@]}"; do build_targets+=("fuzz_$t"); done
fi
if ! cmake --build "$build" --target "${build_targets[@]}" -j "${TOONSTAGE_JOBS:-2}" \
  >"$build/fuzz-build.log" 2>&1; then
  grep -E 'error|FAILED' "$build/fuzz-build.log" | head -20
  echo "fuzz.sh: the fuzz build failed (log: $build/fuzz-build.log)" >&2
  exit 2
fi
if [ ${#targets[@]} -eq 0 ]; then
  for t in bvh c3d c3d_params hub config api_json; do
    [ -x "$build/tests/fuzz/fuzz_$t" ] && targets+=("$t")
  done
fi

# --- seed corpora
seeds=$build/fuzz-seeds
rm -rf "$seeds"
mkdir -p "$seeds"
add_dir() {  # add_dir TARGET DIR: every regular file of DIR
  [ -d "$2" ] || return 0
  find "$2" -maxdepth 1 -type f ! -name '.*' -exec cp {} "$seeds/$1/" \;
}
# A real BVH cut to its hierarchy and first N frames, with a matching Frames: line (small
# seeds mutate faster than 400 KB clips, and every section is still there).
bvh_head() {  # bvh_head FILE FRAMES OUT
  awk -v n="$2" '
    BEGIN { data = 0 }
    data == 0 && /^[[:space:]]*Frames:/ { sub(/Frames:.*/, "Frames: " n); print; next }
    data == 0 && /^[[:space:]]*Frame Time/ { print; data = 1; next }
    data == 0 { print; next }
    data >= 1 && data <= n { print; data++ }' "$1" >"$3"
}
for t in "${targets[@]}"; do
  mkdir -p "$seeds/$t"
  add_dir "$t" "tests/fuzz/seeds/$t"
  add_dir "$t" "tests/fuzz/regressions/$t"
  add_dir "$t" "tests/fuzz/corpus/$t"
done
if [ -d "$seeds/bvh" ] && [ -d "$shared/bvh" ]; then
  for f in "$shared"/bvh/*.bvh; do
    b=$(basename "$f" .bvh)
    bvh_head "$f" 3 "$seeds/bvh/$b-3frames.bvh"
    cp "$f" "$seeds/bvh/"  # whole file too (truncated by -max_len: a cut-short recording)
  done
fi
if [ -d "$seeds/c3d" ]; then
  # Intel, DEC and MIPS processors, integer and float storage, analog channels, force plates.
  for d in c3d c3d-org; do
    [ -d "$shared/$d" ] && find "$shared/$d" -name '*.c3d' -exec cp {} "$seeds/c3d/" \;
  done
fi
if [ -d "$seeds/c3d_params" ]; then
  # The parameter section of each real C3D file (block byte 0 of the header .. the header's data
  # block), the input fuzz_c3d_params takes.
  for d in c3d c3d-org; do
    [ -d "$shared/$d" ] || continue
    for f in "$shared/$d"/*.c3d; do
      pblock=$(od -An -tu1 -j0 -N1 "$f" | tr -d ' ')
      dblock=$(od -An -tu2 --endian=little -j16 -N2 "$f" | tr -d ' ')
      [ "$(od -An -tu1 -j$(( (pblock - 1) * 512 + 3 )) -N1 "$f" | tr -d ' ')" = 86 ] &&
        dblock=$(od -An -tu2 --endian=big -j16 -N2 "$f" | tr -d ' ')
      [ "$pblock" -ge 1 ] && [ "$dblock" -gt "$pblock" ] || continue
      dd if="$f" of="$seeds/c3d_params/$(basename "$f" .c3d)-params.bin" bs=512 \
        skip=$(( pblock - 1 )) count=$(( dblock - pblock )) status=none
    done
  done
fi
if [ -d "$seeds/config" ]; then
  find config -name '*.yaml' -exec cp {} "$seeds/config/" \;
fi
if [ -d "$seeds/hub" ] && [ -f tests/drivers/fixtures/hub_stream.hex ]; then
  # The golden capture as raw transport bytes (first byte even = stream mode of the target).
  { printf '\x00'; tr -s ' \n' '\n\n' <tests/drivers/fixtures/hub_stream.hex | grep -v '^$' |
      while read -r h; do printf "\\x$h"; done; } >"$seeds/hub/golden-stream.bin"
fi

# --- run
declare -A max_len=([bvh]=65536 [c3d]=65536 [c3d_params]=16384 [hub]=8192 [config]=16384
                   [api_json]=16384)
declare -A rss_mb=([c3d_params]=256)
declare -A malloc_mb=([c3d_params]=64)
# ASan holds freed memory in a quarantine (256 MB by default) that RSS counts: a target with a
# tight RSS limit runs with a small one, so the limit measures what the parser keeps (the C3D
# parameter walk peaks under 90 MB this way, 230 MB with the default quarantine).
declare -A asan_opts=([c3d_params]=quarantine_size_mb=16)
status=0
summary=()
for t in "${targets[@]}"; do
  bin=$build/tests/fuzz/fuzz_$t
  [ -x "$bin" ] || { echo "fuzz.sh: no target $t in $build" >&2; exit 2; }
  corpus=$build/fuzz-corpus/$t
  art=$build/fuzz-artifacts/$t
  mkdir -p "$corpus" "$art"
  dict=()
  [ -f "tests/fuzz/dict/$t.dict" ] && dict=(-dict="tests/fuzz/dict/$t.dict")
  log=$build/fuzz-$t.log
  echo "== fuzz_$t for ${seconds}s ($(find "$seeds/$t" -type f | wc -l) seeds, corpus $(find "$corpus" -type f | wc -l))"
  before=$(find "$art" -type f | wc -l)
  # -rss_limit_mb / -malloc_limit_mb: the whole process, and any single allocation of a parser,
  # stay under these for inputs this small (the "never allocates unbounded memory" rule);
  # -timeout: a hang or quadratic blow-up fails.
  set +e
  ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}${asan_opts[$t]:-}" \
    "$bin" "$corpus" "$seeds/$t" -max_total_time="$seconds" -seed="$seed" -max_len="${max_len[$t]}" \
    -rss_limit_mb="${rss_mb[$t]:-2048}" -malloc_limit_mb="${malloc_mb[$t]:-512}" -timeout=10 \
    -print_final_stats=1 \
    -artifact_prefix="$art/" "${dict[@]}" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -m1 'stat::number_of_executed_units' "$log" | awk '{print $2}')
  cov=$(grep -E '^#[0-9]+.*cov:' "$log" | tail -1 | sed -E 's/.*cov: ([0-9]+).*/\1/')
  after=$(find "$art" -type f | wc -l)
  if [ "$rc" -ne 0 ] || [ "$after" -gt "$before" ]; then
    status=1
    new=$(ls -t "$art" | head -1)
    summary+=("$(printf '%-9s FAILED  execs=%s cov=%s reproducer=%s' "$t" "${execs:-?}" "${cov:-?}" "$art/$new")")
    grep -E 'ERROR|SUMMARY|what\(\)|violated' "$log" | head -5 | sed 's/^/    /'
    if [ "$save" = 1 ] && [ -n "$new" ]; then
      mkdir -p "tests/fuzz/regressions/$t"
      cp "$art/$new" "tests/fuzz/regressions/$t/"
      echo "    saved as tests/fuzz/regressions/$t/$new"
    fi
  else
    summary+=("$(printf '%-9s ok      execs=%s (%s/s) cov=%s corpus=%s' "$t" "${execs:-?}" \
      "$(( ${execs:-0} / (seconds > 0 ? seconds : 1) ))" "${cov:-?}" "$(find "$corpus" -type f | wc -l)")")
  fi
done
echo "== fuzz summary (${seconds}s per target, logs in $build/fuzz-*.log)"
printf '%s\n' "${summary[@]}"
exit $status
