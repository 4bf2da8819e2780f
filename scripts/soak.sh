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
# Faults (issues 8 and 16), each injected through the stage config's fault keys or by the soak
# itself. A fault that cannot be injected FAILS the soak (TOONSTAGE_SOAK_ALLOW_MISSING="a,b"
# lets named ones be missing, printed as such):
#   hub unplug/replug every 30 s         markers.faults.unplug_every_s / unplug_s
#   a long unplug (9 s, > the watchdog)  markers.faults.long_unplug_every_s / long_unplug_s,
#                                        every max(60, SECONDS/6) s of stream
#   1% corrupted hub packets             markers.faults.corrupt_ratio (counted by crc_errors)
#   a camera stalls for 2 s              cameras[0].faults.stall_at_s / stall_s (at 12 s of frames)
#   Aravis fake camera packet loss       arv-fake-gv-camera-0.8 -r 10 (1% of GVSP packets lost)
#                                        on 127.0.0.1, an extra `aravis` camera in the config
#   an MJPEG client that stops reading   a raw socket on /stream.mjpeg, never read (always)
#   a take into a full disk              a 1 MB tmpfs mounted over the takes folder for one take
#                                        (needs root and mount); the take must stop with
#                                        "No space left on device" while poses keep flowing
#   SIGKILL mid-take, then recover       after the main run, a second daemon on the same state:
#                                        a take, SIGKILL, `toonstage recover`, frames vs poses
# The daemon gets a NOTIFY_SOCKET the soak reads itself, with WATCHDOG_USEC (4 s): READY=1 must
# come and WATCHDOG=1 pings never be further apart than WATCHDOG_USEC (systemd would have killed
# the daemon), across every unplug.
# Takes are recorded back to back through the API (POST /api/takes, /api/takes/stop) and every
# one is re-read by soak_check_take at the end.
#
# Pass: the daemon never exits; every fault is injected and reported by the daemon (a counter
# moves: reconnects, crc_errors, drops, client drops, the recorder's error); frames keep flowing
# (no gap over 1 s outside a fault window); RSS growth from the end of the warm-up to the end
# under 5%; fds and threads back to their warm-up count; every take valid; the killed take
# recovered with its frames matching the poses. The figures are printed at the end (with the RSS
# slope per hour from one sample a minute); exit status 0 on pass.
#
# Showing that a check can fail: TOONSTAGE_SOAK_SABOTAGE="name,..." reports the named faults as
# injected but leaves them out (hub_unplug, long_unplug, hub_corrupt, camera_stall, full_disk: a
# 1 GB tmpfs instead of 2 MB), or makes them real: freeze (SIGSTOP the daemon for longer than
# the watchdog), recover (truncate the killed take's journal to a third before recovering).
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
    -h|--help) sed -n '2,44p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
# Below 90 s the long unplug (at 60 s of stream) is never reached and the full-disk take and the
# warm-up do not fit: the soak would fail on its own schedule.
[ "$seconds" -ge 90 ] || { echo "soak.sh: -t must be at least 90 (got $seconds)" >&2; exit 2; }
daemon=$build/firmware-host/daemon/toonstaged
cli=$build/firmware-host/cli/toonstage
checker=$build/tests/soak/soak_check_take
for b in "$daemon" "$cli" "$checker"; do
  [ -x "$b" ] || { echo "soak.sh: $b not built (cmake --build $build --target $(basename "$b"))" >&2; exit 2; }
done
sabotage=",${TOONSTAGE_SOAK_SABOTAGE:-},"
allow_missing=",${TOONSTAGE_SOAK_ALLOW_MISSING:-},"
sabotaged() { [[ "$sabotage" == *",$1,"* ]]; }
faults=(hub_unplug long_unplug hub_corrupt camera_stall aravis_loss mjpeg_stall full_disk kill_recover)

work=$(mktemp -d /tmp/toonstage-soak.XXXXXX)
state=$work/state
mkdir -p "$state/takes"
chmod 700 "$state"
log=$work/daemon.log
pids_to_stop=()
fake_pid=
listener_pid=
full_mnt=
cleanup() {
  for p in "${pids_to_stop[@]}" $fake_pid $listener_pid; do kill "$p" 2>/dev/null || true; done
  [ -n "$full_mnt" ] && umount -l "$full_mnt" 2>/dev/null
  exec 3>&- 2>/dev/null || true
}
trap cleanup EXIT
now_s() { awk '{ print $1 }' /proc/uptime; }  # CLOCK_BOOTTIME, as the listener stamps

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
    sabotaged "$name" || marker_faults+=("$@")
  else
    fault_state[$name]="NOT INJECTED: $(grep -m1 -o "key '[^']*'.*" "$work/check-$name.log" || tail -1 "$work/check-$name.log")"
  fi
}
marker_faults=()
long_every=$(( seconds / 6 )); [ "$long_every" -lt 60 ] && long_every=60
long_s=9        # longer than the watchdog interval below
watchdog_s=4    # WATCHDOG_USEC: the daemon pings every 2 s
try_fault hub_unplug "unplug_every_s: 30" "unplug_s: 1"
try_fault long_unplug "long_unplug_every_s: $long_every" "long_unplug_s: $long_s"
try_fault hub_corrupt "corrupt_ratio: 0.01"
if [ ${#marker_faults[@]} -gt 0 ]; then
  with_marker_faults "$config" "$config.new" "${marker_faults[@]}"
  mv "$config.new" "$config"
fi
# The camera stall: the first camera stops for 2 s at its 12th second of frames. Not later: a
# sim camera's frame index runs behind the wall clock when the renderer does not keep up (at a
# load of 12 on 2 cores: 5 fps), and a stall at "mid-soak" of frames was never reached.
stall_at=12
if grep -q '{name: cam0,' "$config"; then
  sabotaged camera_stall ||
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
# The full disk: a tmpfs mounted over the takes folder for one take (root and mount needed).
probe_mnt=$work/mount-probe
mkdir -p "$probe_mnt"
if mount -t tmpfs -o size=1m tmpfs "$probe_mnt" 2>"$work/mount-probe.log"; then
  umount "$probe_mnt"
  fault_state[full_disk]=injected
else
  fault_state[full_disk]="NOT INJECTED: cannot mount a tmpfs ($(head -1 "$work/mount-probe.log"))"
fi
fault_state[kill_recover]=injected

# --- the watchdog listener: the daemon's sd_notify datagrams, stamped on CLOCK_BOOTTIME
notify_sock=$work/notify.sock
notify_log=$work/notify.log
python3 - "$notify_sock" "$notify_log" <<'EOF' &
import socket, sys, time
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1])
with open(sys.argv[2], "w", buffering=1) as out:
    while True:
        data = s.recv(65536)
        t = time.clock_gettime(time.CLOCK_BOOTTIME)
        for line in data.decode(errors="replace").split("\n"):
            if line:
                out.write("%.3f %s\n" % (t, line))
EOF
listener_pid=$!
for _ in $(seq 50); do [ -S "$notify_sock" ] && break; sleep 0.1; done
[ -S "$notify_sock" ] || { echo "soak: FAIL: the notify listener did not start"; exit 1; }

# --- start the daemon
NOTIFY_SOCKET=$notify_sock WATCHDOG_USEC=$(( watchdog_s * 1000000 )) \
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
device_field() {  # device_field DEVICE KEY: one number of a device in /api/status (counters.X too)
  { curl -s --max-time 5 "$base/api/status" || true; } | python3 -c '
import json, sys
try:
    d = json.load(sys.stdin)
except Exception:
    print(0); sys.exit()
for dev in d.get("devices", []):
    if dev.get("name") == sys.argv[1]:
        v = dev.get(sys.argv[2], dev.get("counters", {}).get(sys.argv[2], 0))
        print(int(v) if isinstance(v, (int, float)) else 0); sys.exit()
print(0)' "$1" "$2"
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
recorder_field() {  # recorder_field KEY: a field of /api/status's recorder, as text
  { curl -s --max-time 5 "$base/api/status" || true; } | python3 -c '
import json, sys
try:
    print(json.load(sys.stdin).get("recorder", {}).get(sys.argv[1], ""))
except Exception:
    print("")' "$1"
}
hub_streaming() {  # the markers device is connected (the in-process emulator's socketpair is 2 fds)
  { curl -s --max-time 5 "$base/api/status" || true; } | python3 -c '
import json, sys
try:
    d = json.load(sys.stdin)
except Exception:
    sys.exit(1)
sys.exit(0 if any(x.get("kind") == "markers" and x.get("state") == "streaming" for x in d.get("devices", [])) else 1)'
}
wait_hub_streaming() {  # fd counts are compared with the hub connected, never mid-unplug
  for _ in $(seq 30); do hub_streaming && return 0; sleep 0.5; done
  return 1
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
wait_idle() {  # the recorder finished the last take (it finishes in the background)
  for _ in $(seq 240); do
    curl -s --max-time 2 "$base/api/status" | grep -q '"state":"idle"' && return 0
    sleep 0.5
  done
  return 1
}

# The full-disk phase: between two takes, a small tmpfs over the takes folder; one take into
# it must stop by itself with ENOSPC while poses keep flowing; then the tmpfs goes away.
full_disk_result="not run"
full_disk_phase() {
  take_stop
  wait_idle || { full_disk_result="the recorder never became idle before the phase"; return; }
  local size=1m
  sabotaged full_disk && size=1g
  if ! mount -t tmpfs -o "size=$size" tmpfs "$state/takes"; then
    full_disk_result="mount failed"; return
  fi
  full_mnt=$state/takes
  local p0 err="" i
  p0=$(metric toonstage_poses_total)
  take_start fulldisk
  for i in $(seq 40); do
    sleep 0.5
    [ "$(recorder_field recording)" = "False" ] && { err=$(recorder_field last_error); break; }
  done
  local p1
  p1=$(metric toonstage_poses_total)
  take_stop
  wait_idle || true
  umount "$state/takes" 2>/dev/null || umount -l "$state/takes"
  full_mnt=
  if [[ "$err" == *"No space left on device"* ]]; then
    full_disk_result="stopped: $err; poses $p0 -> $p1 meanwhile"
    fault_seen[full_disk]=1
    [ $(( p1 - p0 )) -gt 60 ] || fail_later+=("poses stopped during the full-disk take ($p0 -> $p1)")
  else
    full_disk_result="the take did not stop with ENOSPC within 20 s (last_error: ${err:-none})"
  fi
}

declare -A fault_seen=()
fail_later=()
# Warm-up: the pipeline's queues, the renderer and the allocator settle before the baseline.
warmup=$(( seconds / 10 )); [ "$warmup" -lt 20 ] && warmup=20; [ "$warmup" -gt 60 ] && warmup=60
# The first hub unplug/replug (at 30 s) happens inside the warm-up too: the reconnect path's
# first-time allocations (a new transport, its buffers) belong to the baseline, not to growth.
[ "${fault_state[hub_unplug]:-}" = injected ] && [ "$warmup" -lt 34 ] && warmup=34
echo "== soak: ${seconds}s on $base (pid $dpid), warm-up ${warmup}s, work dir $work"
echo "   machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(uname -r); load $(cut -d' ' -f1-3 /proc/loadavg)"
load_start=$(cut -d' ' -f1-3 /proc/loadavg)
# One take is recorded during the warm-up too, so the recorder's buffers (video encoder, writers)
# are part of the baseline rather than counted as growth.
take_start warmup
sleep "$warmup"
take_stop
sleep 1
kill -0 "$dpid" 2>/dev/null || { echo "soak: FAIL: the daemon died during warm-up"; tail -5 "$log"; exit 1; }
# A baseline taken during a hub unplug was 2 fds low (the 1-hour soak of 2026-12-22: 18, then
# 20 at the end, the count every 90 s run starts and ends with).
wait_hub_streaming || true
read -r rss0 fds0 thr0 < <(sample)
t_base=$(now_s)
: >"$work/rss.tsv"
echo "0 $rss0 $fds0 $thr0" >>"$work/rss.tsv"

# The MJPEG client that stops reading: request the stream on a raw socket and never read.
exec 3<>"/dev/tcp/127.0.0.1/$port" || { echo "soak: FAIL: cannot connect"; tail -5 "$log"; exit 1; }
printf 'GET /stream.mjpeg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n' >&3
client_drops0=$(metric toonstage_monitor_client_drops_total)
take_n=0
take_start $take_n
take_every=$(( seconds / 3 )); [ "$take_every" -lt 20 ] && take_every=20
full_disk_at=5
freeze_at=$(( (seconds - warmup) / 3 ))
poses_prev=$(metric toonstage_poses_total)
toon_prev=$(metric toonstage_toon_frames_total)
max_gap=0 gap=0 t=0 died=0 last_pose_t=0 seen_pose_t=0 full_disk_done=0 froze=0
# The loop runs on the wall clock: time spent in its phases (the full disk, the take stops)
# counts in the soak's length, and a gap is seconds without a new pose.
loop_start=$SECONDS
long_ms=$(( long_s * 1000 ))
long_seen_log=0 window_until=-1 long_windows=() long_reconnects0=0 long_reported=0 long_gap=0
while [ "$t" -lt $(( seconds - warmup )) ]; do
  sleep 1
  t_prev=$t
  t=$(( SECONDS - loop_start ))
  if ! kill -0 "$dpid" 2>/dev/null; then died=1; break; fi
  poses=$(metric toonstage_poses_total)
  [ "$poses" -gt "$poses_prev" ] && { last_pose_t=$t; seen_pose_t=$t; }
  gap=$(( t - last_pose_t ))
  # A long unplug is a fault window: the emulator logs it; poses may stop for its length plus
  # the reconnect backoff, and must flow again after it. A reconnect must be reported in it.
  n_long=$(grep -c "unplugged for $long_ms ms" "$log" || true)
  if [ "$n_long" -gt "$long_seen_log" ]; then
    long_seen_log=$n_long
    window_start=$(awk -v a="$(now_s)" 'BEGIN { printf "%.2f", a - 1.5 }')
    window_until=$(( t + long_s + 4 ))
    long_reconnects0=$(metric_dev toonstage_device_reconnects_total markers)
  fi
  if [ "$window_until" -ge 0 ] && [ "$t" -le "$window_until" ]; then
    [ $(( t - seen_pose_t )) -gt "$long_gap" ] && long_gap=$(( t - seen_pose_t ))
    gap=0
    last_pose_t=$t
  fi
  if [ "$window_until" -ge 0 ] && [ "$t" -ge "$window_until" ]; then
    window_until=-1
    {
      long_windows+=("$window_start $(awk -v a="$(now_s)" 'BEGIN { printf "%.2f", a - 4 }')")
      [ "$(metric_dev toonstage_device_reconnects_total markers)" -gt "$long_reconnects0" ] &&
        long_reported=$(( long_reported + 1 ))
    }
  fi
  [ "$gap" -gt "$max_gap" ] && max_gap=$gap
  # Each event once, when the wall clock passes its time.
  if [ "$full_disk_done" = 0 ] && [ "$t" -ge "$full_disk_at" ] &&
     [ "${fault_state[full_disk]}" = injected ]; then
    full_disk_done=1
    full_disk_phase
    take_n=$(( take_n + 1 )); take_start $take_n
    poses_prev=$(metric toonstage_poses_total)
    t=$(( SECONDS - loop_start ))
    last_pose_t=$t
    continue
  elif [ $(( t / take_every )) -gt $(( t_prev / take_every )) ]; then
    take_stop; take_n=$(( take_n + 1 )); take_start $take_n
  fi
  if [ "$froze" = 0 ] && [ "$t" -ge "$freeze_at" ] && sabotaged freeze; then
    froze=1
    echo "   (sabotage: SIGSTOP for $(( watchdog_s + 2 )) s)"
    kill -STOP "$dpid"; sleep $(( watchdog_s + 2 )); kill -CONT "$dpid"
    poses_prev=$(metric toonstage_poses_total)
    t=$(( SECONDS - loop_start ))
    last_pose_t=$t
    continue  # the gap of the freeze is the watchdog's to catch
  fi
  poses_prev=$poses
  if [ $(( t / 60 )) -gt $(( t_prev / 60 )) ]; then
    read -r r f th < <(sample)
    echo "$t $r $f $th" >>"$work/rss.tsv"
  fi
done
t_loop_end=$SECONDS
if [ "$died" = 0 ]; then
  take_stop
  # A healthy reader still gets frames while the stalled client holds its connection.
  reader_bytes=$(curl -s --max-time 3 "$base/stream.mjpeg" 2>/dev/null | wc -c || true)
  toon_end=$(metric toonstage_toon_frames_total)
  drops=$(metric toonstage_drops_total)
  client_drops=$(( $(metric toonstage_monitor_client_drops_total) - client_drops0 ))
  read -r rss1 fds1 thr1 < <(sample)
  echo "$t $rss1 $fds1 $thr1" >>"$work/rss.tsv"
  reconnects=$(metric_dev toonstage_device_reconnects_total markers)
  crc_errors=$(device_field markers crc_errors)
  marker_frames=$(device_field markers frames)
  marker_errors=$(device_field markers errors)
  # Each injected fault must show in the daemon's own reports: a hub unplug as a reconnect
  # (the long ones counted apart), corruption as CRC errors (not "errors": unplugs count there).
  fault_seen[hub_unplug]=$(( reconnects - long_reported ))
  fault_seen[long_unplug]=$long_reported
  fault_seen[hub_corrupt]=$crc_errors
  fault_seen[camera_stall]=$(metric_dev toonstage_device_drops_total cam0)
  fault_seen[aravis_loss]=$(device_counters gige0)
  fault_seen[mjpeg_stall]=$client_drops
fi
exec 3>&-

# fds and threads once the stalled client is gone and the last take is finalised (a take
# finishes in the background after its stop: wait for the recorder to be idle).
wait_idle || true
sleep 2
if [ "$died" = 0 ]; then
  wait_hub_streaming || true
  read -r _ fds2 thr2 < <(sample)
fi
kill -TERM "$dpid" 2>/dev/null || true
rc=0
wait "$dpid" || rc=$?
pids_to_stop=()

# --- SIGKILL mid-take, then `toonstage recover`: a second daemon on the same state folder
kill_result="not run"
kill_phase() {
  : >"$work/port"
  "$daemon" --allow-root -c "$config" --state-dir "$state" --port 0 --port-file "$work/port" \
    --log info >"$work/daemon-kill.log" 2>&1 &
  dpid=$!
  pids_to_stop+=("$dpid")
  local i
  for i in $(seq 1 600); do
    [ -s "$work/port" ] && break
    kill -0 "$dpid" 2>/dev/null || { kill_result="the second daemon exited at start"; return; }
    sleep 0.1
  done
  port=$(cat "$work/port"); base=http://127.0.0.1:$port
  for i in $(seq 100); do [ "$(metric toonstage_poses_total)" -gt 120 ] && break; sleep 0.1; done
  take_start killed
  local p0 p1
  p0=$(metric toonstage_poses_total)
  sleep 6
  p1=$(metric toonstage_poses_total)
  kill -KILL "$dpid"
  wait "$dpid" 2>/dev/null || true
  pids_to_stop=()
  local take=$state/takes/soak-killed
  [ -f "$take/journal.tsj" ] || { kill_result="no journal in $take after SIGKILL"; return; }
  if sabotaged recover; then
    local sz; sz=$(stat -c %s "$take/journal.tsj"); truncate -s $(( sz / 3 )) "$take/journal.tsj"
  fi
  if ! "$cli" recover "$take" >"$work/recover.log" 2>&1; then
    kill_result="toonstage recover failed (see $work/recover.log)"; return
  fi
  local frames check valid=1
  check=$("$checker" "$take" 2>&1) || valid=0
  frames=$(sed -n 's/.*: bvh \([0-9-]*\) frames.*/\1/p' <<<"$check" | head -1)
  local want=$(( p1 - p0 ))
  # The journal is written as poses come (no fsync needed against SIGKILL: the page cache
  # survives it); allowed: the records still queued at the kill (0.5 s) and the poses between
  # the take's start and the first count (0.5 s).
  local slack=60
  kill_frames="$frames frames recovered for $want poses"
  if [ -z "$frames" ] || [ "$frames" -lt $(( want - slack )) ] || [ "$frames" -gt $(( want + slack )) ]; then
    kill_result="recovered take has ${frames:-no} frames, poses during the take $want (allowed ±$slack)"
    [ "$valid" = 1 ] || kill_result+="; not valid: $(grep -m1 INVALID <<<"$check")"
  elif [ "$valid" = 0 ]; then
    kill_result="the recovered take is not valid: $(grep -m1 INVALID <<<"$check")"
  else
    kill_result="ok: $kill_frames"
    fault_seen[kill_recover]=1
  fi
}
t_stopped=$SECONDS
[ "$died" = 0 ] && [ "$rc" -eq 0 ] && kill_phase
t_killed=$SECONDS

# --- the watchdog: READY=1, then no two WATCHDOG=1 further apart than WATCHDOG_USEC
kill "$listener_pid" 2>/dev/null || true
wait "$listener_pid" 2>/dev/null || true
listener_pid=
printf '%s\n' "${long_windows[@]}" >"$work/long-windows.txt"
watchdog_report=$(python3 - "$notify_log" "$watchdog_s" "$work/long-windows.txt" <<'EOF'
import sys
log, limit, windows = sys.argv[1], float(sys.argv[2]), sys.argv[3]
ready = stop = None
pings = []
status = []
for line in open(log):
    t, _, msg = line.rstrip("\n").partition(" ")
    t = float(t)
    if msg == "READY=1" and ready is None: ready = t
    elif msg == "WATCHDOG=1": pings.append(t)
    elif msg == "STOPPING=1" and stop is None: stop = t
    elif msg.startswith("STATUS="): status.append(msg)
problems = []
if ready is None: problems.append("no READY=1")
if stop is None: problems.append("no STOPPING=1")
worst = 0.0
if ready is not None and stop is not None:
    marks = [ready] + [p for p in pings if ready <= p <= stop] + [stop]
    gaps = [b - a for a, b in zip(marks, marks[1:])]
    worst = max(gaps) if gaps else 0.0
    if worst > limit:
        problems.append("WATCHDOG=1 pings %.1f s apart (WATCHDOG_USEC %.0f s): systemd would have killed the daemon" % (worst, limit))
for w in open(windows):
    if not w.strip(): continue
    a, b = map(float, w.split())
    n = sum(1 for p in pings if a <= p <= b)
    if n < int((b - a) / (limit / 2)) - 1:
        problems.append("only %d pings during the long unplug %.0f-%.0f" % (n, a, b))
print("%d pings, longest interval %.2f s (limit %.0f s); %d STATUS= lines" % (len(pings), worst, limit, len(status)))
for p in problems: print("PROBLEM " + p)
EOF
)
grep -q '^PROBLEM' <<<"$watchdog_report" && while read -r l; do fail_later+=("watchdog: ${l#PROBLEM }"); done < <(grep '^PROBLEM' <<<"$watchdog_report")

# --- checks and figures
fail=("${fail_later[@]}")
[ "$died" = 1 ] && fail+=("the daemon exited during the soak (see $log)")
[ "$rc" -ne 0 ] && fail+=("the daemon exited with status $rc on SIGTERM")
for f in "${faults[@]}"; do
  if [ "${fault_state[$f]}" != injected ] && [[ "$allow_missing" != *",$f,"* ]]; then
    fail+=("fault $f could not be injected: ${fault_state[$f]}")
  fi
done
if [ "$died" = 0 ]; then
  growth=$(awk -v a="$rss0" -v b="$rss1" 'BEGIN { printf "%.2f", (b - a) * 100.0 / a }')
  awk -v g="$growth" 'BEGIN { exit !(g >= 5.0) }' && fail+=("RSS grew ${growth}% after warm-up (limit 5%)")
  [ "$fds2" -gt "$fds0" ] && fail+=("file descriptors grew: $fds0 -> $fds2")
  [ "$thr2" -gt "$thr0" ] && fail+=("threads grew: $thr0 -> $thr2")
  # Least squares over the minute samples after the warm-up, in kB per hour.
  # Fewer than five samples (a CI soak) say nothing about a trend.
  rss_slope=$(awk '{ n++; x += $1; y += $2; xx += $1 * $1; xy += $1 * $2 }
    END { d = n * xx - x * x; if (n < 5 || d == 0) print "n/a"; else printf "%.0f", (n * xy - x * y) / d * 3600 }' "$work/rss.tsv")
  # A hub unplug stops poses for its length; after the replug they must flow within 1 s (one
  # more second of sampling granularity).
  allowed_gap=1
  [ "${fault_state[hub_unplug]}" = injected ] && allowed_gap=3
  [ "$max_gap" -gt "$allowed_gap" ] && fail+=("no new pose for ${max_gap}s in a row (allowed ${allowed_gap}s)")
  for f in "${faults[@]}"; do
    if [ "${fault_state[$f]}" = injected ] && [ "${fault_seen[$f]:-0}" -le 0 ]; then
      case $f in
        full_disk) fail+=("fault full_disk: $full_disk_result") ;;
        kill_recover) fail+=("fault kill_recover: $kill_result") ;;
        *) fail+=("fault $f was injected but the daemon never reported it") ;;
      esac
    fi
  done
  [ "${reader_bytes:-0}" -gt 0 ] || fail+=("a second MJPEG reader got nothing while a client was stalled")
  [ "$client_drops" -gt 0 ] || fail+=("the stalled MJPEG client was never reported (client drops did not move)")
fi
takes=()
for d in "$state"/takes/soak-*; do [ -d "$d" ] && [ "$(basename "$d")" != soak-killed ] && takes+=("$d"); done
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
for f in "${faults[@]}"; do
  printf '  fault %-13s %s' "$f" "${fault_state[$f]}"
  sabotaged "$f" && printf ' (SABOTAGED: left out)'
  if [ "${fault_state[$f]}" = injected ]; then
    injected=$(( injected + 1 ))
    [ "$died" = 0 ] && survived=$(( survived + 1 ))
    [ "$died" = 0 ] && printf ' (reported: %s)' "${fault_seen[$f]:-0}"
  fi
  printf '\n'
done
echo "  faults injected:      $injected of ${#faults[@]} kinds, survived: $survived"
if [ "$died" = 0 ]; then
  echo "  poses:                $poses_prev (longest gap without a new pose: ${max_gap}s; in the long unplugs: ${long_gap}s)"
  echo "  hub:                  $marker_frames frames, $crc_errors CRC errors ($marker_errors device errors, unplugs included), $reconnects reconnects ($long_reported after a ${long_s}s unplug)"
  echo "  toon frames:          $(( toon_end - toon_prev )) during the soak"
  echo "  pipeline drops:       $drops; stalled-client drops: $client_drops; healthy reader: ${reader_bytes} bytes in 3 s"
  echo "  RSS:                  ${rss0} kB -> ${rss1} kB (${growth}%), slope ${rss_slope} kB/h over $(wc -l <"$work/rss.tsv") samples"
  echo "  fds:                  $fds0 -> $fds1 (after the client left: $fds2)"
  echo "  threads:              $thr0 -> $thr1 (after the client left: $thr2)"
fi
echo "  watchdog:             $(head -1 <<<"$watchdog_report")"
echo "  full disk:            $full_disk_result"
echo "  SIGKILL + recover:    $kill_result"
echo "  takes:                ${#takes[@]} written, $takes_valid valid"
echo "  daemon exit status:   $rc"
echo "  wall time:            ${SECONDS}s: start + warm-up + loop $t_loop_end s, final take + SIGTERM $(( t_stopped - t_loop_end )) s, SIGKILL + recover $(( t_killed - t_stopped )) s"
echo "  load:                 $load_start at the start, $(cut -d' ' -f1-3 /proc/loadavg) at the end"
if [ ${#fail[@]} -gt 0 ]; then
  printf '  FAIL: %s\n' "${fail[@]}"
  echo "  (daemon log: $log)"
  exit 1
fi
echo "  PASS"
rm -rf "$work"
