#!/usr/bin/env bash
# Regenerates docs/gallery/ (issue 17 item 1): `toonstage gallery` on the repository's sample
# data in tests/data — the CMU jump and walk (BVH) and the c3d.org dance (C3D, through the marker
# solve with config/marker-sets/dance-40.yaml) — plus the cage figure on a surface sequence that
# `toonstage skin performer` makes from the jump. Pictures are quantised to 8-bit PNG with
# pngquant when it is installed (apt-get install pngquant), to keep the folder small.
#   TOONSTAGE_BUILD=DIR   build directory (default build/release; configured if absent)
#   TOONSTAGE_JOBS=N      build parallelism (default 2)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${TOONSTAGE_BUILD:-build/release}
jobs=${TOONSTAGE_JOBS:-2}
if [ ! -f "$build/build.ninja" ]; then
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
nice -n 5 cmake --build "$build" -j "$jobs" --target toonstage
cli=$build/firmware-host/cli/toonstage
work=$build/gallery-work
out=docs/gallery
rm -rf "$work"
mkdir -p "$work" "$out"
rm -f "$out"/*.png "$out"/gallery.json "$out"/index.md

# The surface sequence for Fig. 8: the performer skinned from the jump, its rest pose and its
# humanoid cage (the cage the daemon's cage mode uses).
"$cli" skin performer tests/data/bvh/cmu_02_04_jump.bvh --start 60 --frames 120 --every 2 \
  --write-rest "$work/rest.ply" --write-cage "$work/cage.ply" -o "$work/jump-surface"

clips=(tests/data/bvh/cmu_02_04_jump.bvh tests/data/bvh/cmu_12_01_walk.bvh)
dance=(tests/data/c3d-org/Dance.c3d --marker-set config/marker-sets/dance-40.yaml)
"$cli" gallery "${clips[@]}" --surface "$work/jump-surface" --cage "$work/cage.ply" \
  --bind "$work/rest.ply" -o "$out"
# The dance has its own marker set, so its picture is a second run into the same folder
# (gallery.json and index.md list both runs' figures).
"$cli" gallery "${dance[@]}" --figures stretch --append -o "$out"

if command -v pngquant >/dev/null; then
  for f in "$out"/*.png; do
    pngquant --force --skip-if-larger --quality 70-95 --output "$f" -- "$f" || true
  done
else
  echo "gallery.sh: pngquant not found, the PNGs stay 24-bit (apt-get install pngquant)" >&2
fi
du -ch "$out"/*.png | tail -1
