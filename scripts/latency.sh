#!/usr/bin/env bash
# End-to-end latency of the simulated stage (issue 9), measured from outside the daemon.
#
#   scripts/latency.sh [--build DIR] [--seconds N] [--rates "120 240"] [--out DIR]
#       For each rate: starts toonstaged on config/sim-stage.yaml with a test event
#       (performer.step_m: the root jumps 1.6 m along x and back every 0.5 s), then
#       tests/bench/latency/toonstage_latency measures N s in review mode and N s in live mode
#       (switched through PUT /api/params, no restart). Default N = 90.
#   scripts/latency.sh --long SECONDS [--rates 120]
#       One review-mode phase of SECONDS with one stalled MJPEG client (never reads), the toon
#       figure reported per minute (it must not grow). Not run by CI.
#   scripts/latency.sh --smoke
#       A few seconds, pose path only (the CTest `latency.smoke`).
#   --viewer: a headless Chromium keeps the monitor page open during the phases (an operator
#       watching: its MJPEG and SSE clients load the daemon as a browser does).
#
# Results: DIR/latency-<rate>hz[-long].json and the summary lines on stdout.
# Needs: a build with the targets toonstaged and toonstage_latency
#   cmake --build DIR --target toonstaged toonstage_latency
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build"
seconds=90
rates="120 240"
long=0
smoke=0
viewer=0
out=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --rates) rates="$2"; shift 2 ;;
    --long) long="$2"; shift 2 ;;
    --smoke) smoke=1; shift ;;
    --viewer) viewer=1; shift ;;
    --out) out="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
daemon="$build/firmware-host/daemon/toonstaged"
harness="$build/tests/bench/latency/toonstage_latency"
for b in "$daemon" "$harness"; do
  [[ -x "$b" ]] || { echo "$b: not built (cmake --build $build --target toonstaged toonstage_latency)" >&2; exit 2; }
done
work="$(mktemp -d /tmp/toonstage-latency.XXXXXX)"
[[ -n "$out" ]] || out="$work"
mkdir -p "$out"
pid=""
# SIGTERM, then SIGKILL after 10 s (a daemon that hangs on shutdown is reported, not waited for).
stop_daemon() {
  kill -TERM "$pid" 2>/dev/null || return 0
  for _ in $(seq 1 100); do
    kill -0 "$pid" 2>/dev/null || { wait "$pid" 2>/dev/null || true; return 0; }
    sleep 0.1
  done
  echo "WARNING: toonstaged did not stop within 10 s of SIGTERM; killed" >&2
  kill -KILL "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
}
cleanup() {
  if [[ -n "$pid" ]]; then stop_daemon; fi
  [[ "$out" == "$work" ]] || rm -rf "$work"
}
trap cleanup EXIT

step_m=1.6
step_interval=0.5
render_fps=30
rc=0
for rate in $rates; do
  state="$work/state-$rate"
  mkdir -p "$state"
  chmod 700 "$state"
  cfg="$work/stage-$rate.yaml"
  # The embedded sim stage, with the test event, the rate under test, a free port, and OSC off
  # (nobody listens, and another process on this machine may own port 9000).
  sed -e "/^performer:/a\\  step_m: $step_m\\n  step_interval_s: $step_interval" \
      -e "0,/^  rate_hz: 120/s//  rate_hz: $rate/" \
      -e 's/^  port: 8080/  port: 0/' \
      -e '/^osc:/,/^[a-z]/s/^  enabled: true/  enabled: false/' \
      "$root/config/sim-stage.yaml" > "$cfg"
  args=(--config "$cfg" --state-dir "$state" --port 0 --port-file "$state/port")
  [[ $(id -u) -ne 0 ]] || args+=(--allow-root)
  "$daemon" "${args[@]}" > "$work/daemon-$rate.log" 2>&1 &
  pid=$!
  for _ in $(seq 1 300); do
    [[ -s "$state/port" ]] && grep -q "running stage" "$work/daemon-$rate.log" && break
    kill -0 "$pid" 2>/dev/null || { cat "$work/daemon-$rate.log" >&2; exit 1; }
    sleep 0.1
  done
  [[ -s "$state/port" ]] || { echo "toonstaged did not start" >&2; cat "$work/daemon-$rate.log" >&2; exit 1; }
  port="$(cat "$state/port")"
  browser=""
  if [[ $viewer -eq 1 ]]; then
    command -v chromium > /dev/null || { echo "--viewer needs chromium" >&2; exit 2; }
    chromium --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking \
      --user-data-dir="$work/chromium-$rate" --remote-debugging-port=0 --window-size=1400,900 \
      "http://127.0.0.1:$port/" > "$work/chromium-$rate.log" 2>&1 &
    browser=$!
    sleep 3  # the page loads and opens its streams before the phases start
  fi
  common=(--port "$port" --token-file "$state/token" --rate "$rate" --step-m "$step_m"
          --step-interval "$step_interval" --render-fps "$render_fps")
  if [[ $smoke -eq 1 ]]; then
    "$harness" "${common[@]}" --no-toon --settle 1 --phase review:3 --phase live:3 \
      --out "$out/latency-$rate-smoke.json" || rc=1
    # The event must be found in the frame it was injected in (review: a centred filter).
    python3 - "$out/latency-$rate-smoke.json" <<'EOF' || rc=1
import json, sys
d = json.load(open(sys.argv[1]))
review = d["phases"][0]
offsets = review["pose_detected_frame_minus_edge"]
assert review["pose_capture_to_client"]["n"] >= 4, review
# all but the phase's first edge (the harness holds off right after a phase starts)
assert offsets.get("0", 0) >= sum(offsets.values()) - 1, offsets
live = d["phases"][1]
assert live["lookahead_ms"] <= 2 * 1000.0 / d["rate_hz"] + 0.01, live["lookahead_ms"]
assert live["pose_capture_to_client"]["n"] >= 4, live
print("smoke ok")
EOF
  elif [[ "$long" != 0 ]]; then
    "$harness" "${common[@]}" --stall-client --window 60 --phase "review:$long" \
      --out "$out/latency-$rate-long.json" || rc=1
  else
    "$harness" "${common[@]}" --phase "review:$seconds" --phase "live:$seconds" \
      --out "$out/latency-$rate.json" || rc=1
  fi
  [[ -z "$browser" ]] || { kill "$browser" 2>/dev/null; wait "$browser" 2>/dev/null || true; }
  stop_daemon
  pid=""
done
echo "results in $out"
exit $rc
