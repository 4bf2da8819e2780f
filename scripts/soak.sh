#!/usr/bin/env bash
# Soak: runs toonstaged on the simulated stage for a set time while injecting faults, samples
# the process from /proc, records takes, and checks that it survives and does not leak.
#
#   scripts/soak.sh [-t SECONDS] [-b BUILD_DIR] [-c CONFIG]
#
#   -t SECONDS  soak length (default $TOONSTAGE_SOAK_TIME or 600; scripts/test.sh uses 60)
#   -b DIR      build with toonstaged and soak_check_take (default build/release)
#   -c CONFIG   base stage config (default config/sim-stage.yaml)
#
# Faults (issue 8), each injected through the stage config's fault keys when the daemon and
# the simulated devices have them, else reported as NOT INJECTED with the key it needs:
#   hub unplug/replug every 30 s         markers.faults.unplug_every_s / unplug_s
#   1% corrupted hub packets             markers.faults.corrupt_ratio
#   a camera stalls for 2 s              cameras[0].faults.stall_at_s / stall_s (mid-soak)
#   Aravis fake camera packet loss       arv-fake-gv-camera-0.8 -r 10 (1% of GVSP packets lost)
#                                        on 127.0.0.1, an extra `aravis` camera in the config
#   an MJPEG client that stops reading   a raw socket on /stream.mjpeg, never read (always)
# Takes are recorded back to back through the API (POST /api/takes, /api/takes/stop) and every
# one is re-read by soak_check_take at the end.
#
# Pass: the daemon never exits; every injected fault is reported by the daemon (a counter in
# /metrics moves) and frames keep flowing (no gap over 1 s outside a fault window); RSS growth
# from the end of the warm-up to the end under 5%; fds and threads back to their warm-up count;
# every take valid. The figures are printed at the end; exit status 0 on pass.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

seconds=${TOONSTAGE_SOAK_TIME:-600}
build=build/release
base_config=config/sim-stage.yaml
while [ $# -gt 0 ]; do
  case "$1" in
    -t) seconds=$2; shift 2 ;;
    -b) build=$2; shift 2 ;;
    -c) base_config=$2; shift 2 ;;
    -h|--help) sed -n '2,27p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
daemon=$build/firmware-host/daemon/toonstaged
checker=$build/tests/soak/soak_check_take
for b in "$daemon" "$checker"; do
  [ -x "$b" ] || { echo "soak.sh: $b not built (cmake --build $build --target $(basename "$b"))" >&2; exit 2; }
done

work=$(mktemp -d /tmp/toonstage-soak.XXXXXX)
state=$work/state
mkdir -p "$state"
chmod 700 "$state"
log=$work/daemon.log
pids_to_stop=()
fake_pid=
cleanup() {
  for p in "${pids_to_stop[@]}" $fake_pid; do kill "$p" 2>/dev/null || true; done
  exec 3>&- 2>/dev/null || true
}
trap cleanup EXIT

# --- the soak config: the base config plus the fault keys the daemon accepts
config=$work/soak.yaml
cp "$base_config" "$config"
declare -A fault_state=()
# A fault is kept when the daemon accepts its keys (--check-config); the keys go into the
# existing `markers:` mapping (yq is not a dependency, so this is plain text editing).
with_marker_faults() {  # with_marker_faults IN OUT "k: v" ...
  local in=$1 out=$2; shift 2
  local block="  faults:"
  for kv in "$@"; do block+=$'\n'"    $kv"; done
  awk -v b="$block" '{ print } /^markers:[[:space:]]*$/ { print b }' "$in" >"$out"
}
try_fault() {  # try_fault NAME "k: v" ...
  local name=$1; shift
  local f=$work/try-$name.yaml
  with_marker_faults "$config" "$f" "$@"
  if "$daemon" --allow-root --check-config -c "$f" --state-dir "$state" >"$work/check-$name.log" 2>&1; then
    fault_state[$name]=injected
    marker_faults+=("$@")
  else
    fault_state[$name]="NOT INJECTED: $(grep -m1 -o "key '[^']*'.*" "$work/check-$name.log" || tail -1 "$work/check-$name.log")"
  fi
}
marker_faults=()
try_fault hub_unplug "unplug_every_s: 30" "unplug_s: 1"
try_fault hub_corrupt "corrupt_ratio: 0.01"
if [ ${#marker_faults[@]} -gt 0 ]; then
  with_marker_faults "$config" "$config.new" "${marker_faults[@]}"
  mv "$config.new" "$config"
fi
# The camera stall: the first camera stops for 2 s in the middle of the soak.
stall_at=$(( seconds / 2 ))
if grep -q '{name: cam0,' "$config"; then
  sed -i "s/{name: cam0,/{name: cam0, faults: {stall_at_s: $stall_at, stall_s: 2},/" "$config"
  fault_state[camera_stall]=injected
else
  fault_state[camera_stall]="NOT INJECTED: the base config has no sim camera cam0"
fi
# Aravis's fake GigE Vision camera on loopback, losing 1% of its stream packets.
fake=/usr/bin/arv-fake-gv-camera-0.8
if [ -x "$fake" ]; then
  "$fake" -i 127.0.0.1 -s SOAK0001 -r 10 >"$work/fake-camera.log" 2>&1 &
  fake_pid=$!
  sleep 0.5
  awk '{ print } /^cameras:[[:space:]]*(#.*)?$/ {
    print "  - {name: gige0, backend: aravis, device: \"127.0.0.1\", width: 512, height: 512, fps: 20, pixel_format: gray8}" }' \
    "$config" >"$config.new" && mv "$config.new" "$config"
  fault_state[aravis_loss]=injected
else
  fault_state[aravis_loss]="NOT INJECTED: $fake missing (apt-get install aravis-tools)"
fi
fault_state[mjpeg_stall]=injected

# --- start the daemon
"$daemon" --allow-root -c "$config" --state-dir "$state" --port 0 --port-file "$work/port" \
  --log info >"$log" 2>&1 &
dpid=$!
pids_to_stop+=("$dpid")
for _ in $(seq 1 600); do
  [ -s "$work/port" ] && break
  kill -0 "$dpid" 2>/dev/null || { echo "soak: the daemon exited at start"; tail -20 "$log"; exit 1; }
  sleep 0.1
done
port=$(cat "$work/port")
base=http://127.0.0.1:$port
token=$(cat "$state/token")
auth=(-H "Authorization: Bearer $token")
metric() {  # metric NAME: the sum of every sample of that metric in /metrics
  # Never fails (a dead daemon is caught by the kill -0 checks, with its log).
  { curl -s --max-time 5 "$base/metrics" || true; } |
    awk -v n="$1" '$1 == n || index($1, n "{") == 1 { s += $2 } END { printf "%d", s }'
}
metric_dev() {  # metric_dev NAME DEVICE: one device's sample of a metric
  { curl -s --max-time 5 "$base/metrics" || true; } |
    awk -v k="$1{device=\"$2\"}" '$1 == k { s += $2 } END { printf "%d", s }'
}
device_counters() {  # device_counters NAME: drops+errors+reconnects+backend counters, /api/status
  { curl -s --max-time 5 "$base/api/status" || true; } | python3 -c '
import json, sys
try:
    d = json.load(sys.stdin)
except Exception:
    print(0); sys.exit()
n = 0
for dev in d.get("devices", []):
    if dev.get("name") == sys.argv[1]:
        n += dev.get("drops", 0) + dev.get("errors", 0) + dev.get("reconnects", 0)
        n += sum(v for k, v in dev.get("counters", {}).items() if any(w in k for w in ("lost", "resen", "missing", "timeout")))
print(n)' "$1"
}
sample() {  # "rss_kb fds threads"
  local rss thr
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$dpid/status" 2>/dev/null || echo 0)
  thr=$(awk '/^Threads:/ {print $2}' "/proc/$dpid/status" 2>/dev/null || echo 0)
  echo "${rss:-0} $(ls "/proc/$dpid/fd" 2>/dev/null | wc -l) ${thr:-0}"
}
take_start() {
  curl -s --max-time 10 -X POST "${auth[@]}" -H 'Content-Type: application/json' \
    -d "{\"name\": \"soak-$1\"}" "$base/api/takes" >>"$work/takes.log" || true
  echo >>"$work/takes.log"
}
take_stop() { curl -s --max-time 30 -X POST "${auth[@]}" -d '' "$base/api/takes/stop" >>"$work/takes.log" || true; echo >>"$work/takes.log"; }

# Warm-up: the pipeline's queues, the renderer and the allocator settle before the baseline.
warmup=$(( seconds / 10 )); [ "$warmup" -lt 20 ] && warmup=20; [ "$warmup" -gt 60 ] && warmup=60
# The first hub unplug/replug (at 30 s) happens inside the warm-up too: the reconnect path's
# first-time allocations (a new transport, its buffers) belong to the baseline, not to growth.
[ "${fault_state[hub_unplug]:-}" = injected ] && [ "$warmup" -lt 34 ] && warmup=34
echo "== soak: ${seconds}s on $base (pid $dpid), warm-up ${warmup}s, work dir $work"
# One take is recorded during the warm-up too, so the recorder's buffers (video encoder, writers)
# are part of the baseline rather than counted as growth.
take_start warmup
sleep "$warmup"
take_stop
sleep 1
kill -0 "$dpid" 2>/dev/null || { echo "soak: FAIL: the daemon died during warm-up"; tail -5 "$log"; exit 1; }
read -r rss0 fds0 thr0 < <(sample)

# The MJPEG client that stops reading: request the stream on a raw socket and never read.
exec 3<>"/dev/tcp/127.0.0.1/$port" || { echo "soak: FAIL: cannot connect"; tail -5 "$log"; exit 1; }
printf 'GET /stream.mjpeg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n' >&3
client_drops0=$(metric toonstage_monitor_client_drops_total)
take_n=0
take_start $take_n
take_every=$(( seconds / 3 )); [ "$take_every" -lt 20 ] && take_every=20
poses_prev=$(metric toonstage_poses_total)
toon_prev=$(metric toonstage_toon_frames_total)
max_gap=0 gap=0 t=0 died=0
while [ "$t" -lt $(( seconds - warmup )) ]; do
  sleep 1
  t=$(( t + 1 ))
  if ! kill -0 "$dpid" 2>/dev/null; then died=1; break; fi
  poses=$(metric toonstage_poses_total)
  if [ "$poses" -gt "$poses_prev" ]; then gap=0; else gap=$(( gap + 1 )); fi
  [ "$gap" -gt "$max_gap" ] && max_gap=$gap
  poses_prev=$poses
  if [ $(( t % take_every )) -eq 0 ]; then
    take_stop; take_n=$(( take_n + 1 )); take_start $take_n
  fi
done
if [ "$died" = 0 ]; then
  take_stop
  # A healthy reader still gets frames while the stalled client holds its connection.
  reader_bytes=$(curl -s --max-time 3 "$base/stream.mjpeg" 2>/dev/null | wc -c || true)
  toon_end=$(metric toonstage_toon_frames_total)
  drops=$(metric toonstage_drops_total)
  client_drops=$(( $(metric toonstage_monitor_client_drops_total) - client_drops0 ))
  read -r rss1 fds1 thr1 < <(sample)
  # Each injected fault must show in the daemon's own reports.
  declare -A fault_seen=(
    [hub_unplug]=$(metric_dev toonstage_device_reconnects_total markers)
    [hub_corrupt]=$(metric_dev toonstage_device_errors_total markers)
    [camera_stall]=$(metric_dev toonstage_device_drops_total cam0)
    [aravis_loss]=$(device_counters gige0)
    [mjpeg_stall]=$client_drops)
fi
exec 3>&-

# fds and threads once the stalled client is gone and the last take is finalised (a take
# finishes in the background after its stop: wait for the recorder to be idle).
for _ in $(seq 120); do
  curl -s --max-time 2 "$base/api/status" | grep -q '"state":"idle"' && break
  sleep 0.5
done
sleep 2
[ "$died" = 0 ] && read -r _ fds2 thr2 < <(sample)
kill -TERM "$dpid" 2>/dev/null || true
rc=0
wait "$dpid" || rc=$?
pids_to_stop=()

# --- checks and figures
fail=()
[ "$died" = 1 ] && fail+=("the daemon exited during the soak (see $log)")
[ "$rc" -ne 0 ] && fail+=("the daemon exited with status $rc on SIGTERM")
if [ "$died" = 0 ]; then
  growth=$(awk -v a="$rss0" -v b="$rss1" 'BEGIN { printf "%.2f", (b - a) * 100.0 / a }')
  awk -v g="$growth" 'BEGIN { exit !(g >= 5.0) }' && fail+=("RSS grew ${growth}% after warm-up (limit 5%)")
  [ "$fds2" -gt "$fds0" ] && fail+=("file descriptors grew: $fds0 -> $fds2")
  [ "$thr2" -gt "$thr0" ] && fail+=("threads grew: $thr0 -> $thr2")
  # A hub unplug stops poses for its length; after the replug they must flow within 1 s (one
  # more second of sampling granularity).
  allowed_gap=1
  [ "${fault_state[hub_unplug]}" = injected ] && allowed_gap=3
  [ "$max_gap" -gt "$allowed_gap" ] && fail+=("no new pose for ${max_gap}s in a row (allowed ${allowed_gap}s)")
  for f in hub_unplug hub_corrupt camera_stall aravis_loss mjpeg_stall; do
    if [ "${fault_state[$f]}" = injected ] && [ "${fault_seen[$f]:-0}" -le 0 ]; then
      fail+=("fault $f was injected but the daemon never reported it")
    fi
  done
  [ "${reader_bytes:-0}" -gt 0 ] || fail+=("a second MJPEG reader got nothing while a client was stalled")
  [ "$client_drops" -gt 0 ] || fail+=("the stalled MJPEG client was never reported (client drops did not move)")
fi
takes=()
for d in "$state"/takes/soak-*; do [ -d "$d" ] && takes+=("$d"); done
takes_valid=0
if [ ${#takes[@]} -eq 0 ]; then
  fail+=("no take was written (see $work/takes.log)")
else
  if "$checker" "${takes[@]}" >"$work/takes-check.log" 2>&1; then takes_valid=${#takes[@]}; else
    takes_valid=$(grep -c '^  valid' "$work/takes-check.log" || true)
    fail+=("invalid takes (see $work/takes-check.log)")
  fi
fi
grep -E 'runtime error|AddressSanitizer|ThreadSanitizer|terminate called' "$log" >/dev/null &&
  fail+=("sanitizer or terminate output in $log")

injected=0 survived=0
echo "== soak figures (${seconds}s, warm-up ${warmup}s)"
for f in hub_unplug hub_corrupt camera_stall aravis_loss mjpeg_stall; do
  printf '  fault %-13s %s' "$f" "${fault_state[$f]}"
  if [ "${fault_state[$f]}" = injected ]; then
    injected=$(( injected + 1 ))
    [ "$died" = 0 ] && survived=$(( survived + 1 ))
    [ "$died" = 0 ] && printf ' (reported: %s)' "${fault_seen[$f]:-0}"
  fi
  printf '\n' 
done
echo "  faults injected:      $injected of 5 kinds, survived: $survived"
if [ "$died" = 0 ]; then
  echo "  poses:                $poses_prev (longest gap without a new pose: ${max_gap}s)"
  echo "  toon frames:          $(( toon_end - toon_prev )) during the soak"
  echo "  pipeline drops:       $drops; stalled-client drops: $client_drops; healthy reader: ${reader_bytes} bytes in 3 s"
  echo "  RSS:                  ${rss0} kB -> ${rss1} kB (${growth}%)"
  echo "  fds:                  $fds0 -> $fds1 (after the client left: $fds2)"
  echo "  threads:              $thr0 -> $thr1 (after the client left: $thr2)"
fi
echo "  takes:                ${#takes[@]} written, $takes_valid valid"
echo "  daemon exit status:   $rc"
if [ ${#fail[@]} -gt 0 ]; then
  printf '  FAIL: %s\n' "${fail[@]}"
  echo "  (daemon log: $log)"
  exit 1
fi
echo "  PASS"
rm -rf "$work"
