#!/usr/bin/env bash
# Builds toonstage (Release) and runs the daemon on the simulated stage, from nothing on a fresh
# Debian 12 machine (as root). Prints the monitor URL, records a 5 s demo take and keeps the
# latest toon frame in the state directory it names; Ctrl-C or SIGTERM stops it cleanly (a take
# still recording keeps its closed journal: `toonstage recover STATE/takes` finishes it).
#   TOONSTAGE_STATE=DIR   state directory (default build/demo/state)
#   TOONSTAGE_JOBS=N      build parallelism (default nproc)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${TOONSTAGE_JOBS:-$(nproc)}
bash scripts/install-deps.sh
cmake -S . -B build/demo -G Ninja -DCMAKE_BUILD_TYPE=Release -DTOONSTAGE_BUILD_TESTS=OFF \
      -DTOONSTAGE_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build/demo -j "$jobs" --target toonstaged toonstage

state=${TOONSTAGE_STATE:-$PWD/build/demo/state}
mkdir -p "$state"
rm -f "$state/port"
args=(--config config/sim-stage.yaml --state-dir "$state" --port-file "$state/port")
if [ "$(id -u)" -eq 0 ]; then
  # toonstaged refuses to run as root unless told explicitly: on a stage box it runs as its own
  # user under systemd/toonstaged.service. This demo runs as root on a fresh machine, so it says
  # so with --allow-root.
  echo "demo: running as root, so passing --allow-root (production: the toonstage user, systemd)"
  args+=(--allow-root)
fi
build/demo/firmware-host/daemon/toonstaged "${args[@]}" "$@" &
pid=$!
stop() { kill -TERM "$pid" 2>/dev/null || true; wait "$pid" || true; exit 0; }
trap stop INT TERM

for _ in $(seq 1 200); do
  [ -s "$state/port" ] && break
  kill -0 "$pid" 2>/dev/null || { wait "$pid"; exit $?; }
  sleep 0.1
done
port=$(cat "$state/port")
url="http://127.0.0.1:${port}"
echo
echo "demo: monitor      ${url}/   (toon view, skeleton, devices, latency, parameters)"
echo "demo: state dir    ${state}  (token, takes/, latest-toon.jpg)"
echo "demo: API token    ${state}/token"
echo

# A 5 s take through the control API, so there is a recording to look at.
auth="Authorization: Bearer $(cat "$state/token")"
take="demo-$(date -u +%Y%m%d-%H%M%S)"
if curl -fsS -X POST -H "$auth" -H 'Content-Type: application/json' \
        -d "{\"name\":\"${take}\"}" "${url}/api/takes" >/dev/null; then
  sleep 5
  curl -fsS -X POST -H "$auth" -H 'Content-Type: application/json' -d '{}' \
       "${url}/api/takes/stop" >/dev/null &&
    echo "demo: recorded     ${state}/takes/${take}/ (take.bvh, markers.c3d, toon.avi, take.json)"
fi
echo "demo: toon frame   ${state}/latest-toon.jpg (refreshed every 2 s)"
echo "demo: Ctrl-C stops the daemon"
wait "$pid"
