#!/usr/bin/env bash
# CLI smoke test of the surface commands: skin a CMU clip onto the performer, bind its cage,
# cage-filter the sequence (and `toonstage info` on a C3D). Usage: cli_smoke.sh TOONSTAGE
# SOURCE_DIR WORK_DIR. The files come from tests/data ($TOONSTAGE_SHARED_DATA overrides); exit 77
# (CTest: skipped) when they are absent.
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
test "$(ls "$work/seq"/*.ply | wc -l)" -eq 20
grep -q "31 rig joints driven" "$work/skin.txt"
# A bare mesh (MakeHuman) fitted and bound with heat weights, cached; rendered posed by the clip.
mh="${TOONSTAGE_SHARED_DATA:-$src/tests/data}/mesh/makehuman_base.obj"
"$toonstage" skin "$mh" "$bvh" --group body -o "$work/mh" --start 200 --frames 1 \
  --cache "$work/heat" | tee "$work/mh.txt"
grep -q "13380 vertices" "$work/mh.txt" && grep -q "heat weights, up y, facing +z" "$work/mh.txt"
test -f "$work/mh/frame_000200.ply"
"$toonstage" skin "$mh" "$bvh" --group body -o "$work/mh" --start 200 --frames 1 \
  --cache "$work/heat" | grep -q "heat weights (cached)"
"$toonstage" render "$mh" --group body --clip "$bvh" --frame 200 --cache "$work/heat" \
  --width 320 --height 240 -o "$work/mh.png"
test -s "$work/mh.png"
# A joint map that names a joint the rig lacks: the error names the map file, line and joint.
printf 'Hips: Hips\nLeftUpLeg: thigh_l\n' > "$work/map.yaml"
if "$toonstage" skin performer "$bvh" -o "$work/bad" --joint-map "$work/map.yaml" 2> "$work/err.txt"; then
  echo "expected an unknown rig joint to be refused"; exit 1
fi
grep -q "map.yaml:2: rig joint 'thigh_l' is not in the skeleton of performer" "$work/err.txt"
# Frames are numbered by the clip's frame (every 8th from 0), and sequence.json says the rate.
test -f "$work/seq/frame_000152.ply"
grep -q '"rate_hz": 15' "$work/seq/sequence.json"
# Past the clip's end: what was written is said, the numbering follows --start; --frames < 1 and
# a --start past the end are refused.
"$toonstage" skin performer "$bvh" -o "$work/tail" --vertices 1200 --start 100 --every 100 \
  --frames 80 | tee "$work/tail.txt"
# 484 frames: 100, 200, 300 and 400 exist; 76 of the 80 asked for do not.
test "$(ls "$work/tail"/*.ply | wc -l)" -eq 4
test -f "$work/tail/frame_000100.ply" && test -f "$work/tail/frame_000400.ply"
grep -q "wrote       4 frames" "$work/tail.txt"
grep -q "76 of the 80 frames asked for lie past the clip's end" "$work/tail.txt"
if "$toonstage" skin performer "$bvh" -o "$work/bad" --frames -3 2> /dev/null; then
  echo "expected --frames -3 to be refused"; exit 1
fi
if "$toonstage" skin performer "$bvh" -o "$work/bad" --start 100000 2> "$work/err.txt"; then
  echo "expected --start past the end to be refused"; exit 1
fi
grep -q "past the clip's last frame" "$work/err.txt"
"$toonstage" cage-bind "$work/rest.ply" "$work/cage.obj" --resolution 24 --cache "$work/hc" \
  | tee "$work/bind.txt"
grep -q "0 points outside" "$work/bind.txt"
"$toonstage" cage-bind "$work/rest.ply" "$work/cage.obj" --resolution 24 --cache "$work/hc" \
  | grep -q "loaded from the cache"
"$toonstage" cage-filter "$work/seq" "$work/cage.obj" --bind "$work/rest.ply" -o "$work/out" \
  --rate 15 --resolution 24 --cache "$work/hc" --inbetween 1 | tee "$work/filter.txt"
# 20 frames plus one cosine in-between between each consecutive pair.
test "$(ls "$work/out" | wc -l)" -eq 39
# Without --rate the rate is sequence.json's (skin's 120 Hz / 8); with no sequence.json and no
# --rate the command refuses to guess.
"$toonstage" cage-filter "$work/seq" "$work/cage.obj" --bind "$work/rest.ply" -o "$work/out3" \
  --resolution 24 --cache "$work/hc" | tee "$work/filter3.txt"
grep -q "at 15 Hz (sequence.json)" "$work/filter3.txt"
mkdir -p "$work/bare" && cp "$work/seq"/frame_00000*.ply "$work/bare/"
if "$toonstage" cage-filter "$work/bare" "$work/cage.obj" --bind "$work/rest.ply" \
  -o "$work/out4" --resolution 24 --cache "$work/hc" 2> "$work/err.txt"; then
  echo "expected a refusal without --rate or sequence.json"; exit 1
fi
grep -q "pass --rate" "$work/err.txt"
# A mesh sequence whose frames disagree is refused, naming the frame.
cp "$work/rest.ply" "$work/seq/frame_000020.ply"
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' \
  > "$work/seq/frame_000021.ply"
if "$toonstage" cage-filter "$work/seq" "$work/cage.obj" --bind "$work/rest.ply" -o "$work/out2" \
  --resolution 24 --cache "$work/hc" 2> "$work/err.txt"; then
  echo "expected a failure on the mismatched frame"; exit 1
fi
grep -q "frame_000021.ply" "$work/err.txt"
# toonstage info on a C3D: analog samples per channel and the channel count (Vicon.c3d: 38
# channels of 20 samples per frame at 2000 Hz; it used to say "760 samples per frame").
c3d="$(dirname "$bvh")/../c3d/Vicon.c3d"
if [[ -f $c3d ]]; then
  "$toonstage" info "$c3d" | tee "$work/info.txt"
  grep -q "analog: 38 channels at 2000 Hz, 20 samples per channel per frame (760 in all)" \
    "$work/info.txt"
  "$toonstage" info "$c3d" --json | grep -q '"analog_samples_per_channel_per_frame": 20'
fi
echo "surface CLI smoke: ok"
