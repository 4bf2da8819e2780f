#!/usr/bin/env bash
# CLI smoke test of the surface commands: skin a CMU clip onto the performer, bind its cage,
# cage-filter the sequence. Usage: cli_smoke.sh TOONSTAGE SOURCE_DIR WORK_DIR
# The clip comes from tests/data ($TOONSTAGE_SHARED_DATA overrides); exit 77 (CTest: skipped)
# when it is absent.
set -euo pipefail
toonstage=$1 src=$2 work=$3
bvh="${TOONSTAGE_SHARED_DATA:-$src/tests/data}/bvh/cmu_02_04_jump.bvh"
if [[ ! -f $bvh ]]; then
  echo "skipped: $bvh not found (shared data absent)"
  exit 77
fi
rm -rf "$work" && mkdir -p "$work"
"$toonstage" skin performer "$bvh" -o "$work/seq" --vertices 1200 --every 8 --frames 20 \
  --write-rest "$work/rest.ply" --write-cage "$work/cage.obj" | tee "$work/skin.txt"
test "$(ls "$work/seq" | wc -l)" -eq 20
grep -q "31 joints matched" "$work/skin.txt"
"$toonstage" cage-bind "$work/rest.ply" "$work/cage.obj" --resolution 24 --cache "$work/hc" \
  | tee "$work/bind.txt"
grep -q "0 points outside" "$work/bind.txt"
"$toonstage" cage-bind "$work/rest.ply" "$work/cage.obj" --resolution 24 --cache "$work/hc" \
  | grep -q "loaded from the cache"
"$toonstage" cage-filter "$work/seq" "$work/cage.obj" --bind "$work/rest.ply" -o "$work/out" \
  --rate 15 --resolution 24 --cache "$work/hc" --inbetween 1 | tee "$work/filter.txt"
# 20 frames plus one cosine in-between between each consecutive pair.
test "$(ls "$work/out" | wc -l)" -eq 39
# A mesh sequence whose frames disagree is refused, naming the frame.
cp "$work/rest.ply" "$work/seq/frame_000020.ply"
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' \
  > "$work/seq/frame_000021.ply"
if "$toonstage" cage-filter "$work/seq" "$work/cage.obj" --bind "$work/rest.ply" -o "$work/out2" \
  --resolution 24 --cache "$work/hc" 2> "$work/err.txt"; then
  echo "expected a failure on the mismatched frame"; exit 1
fi
grep -q "frame_000021.ply" "$work/err.txt"
echo "surface CLI smoke: ok"
