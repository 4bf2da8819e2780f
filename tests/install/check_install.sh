#!/usr/bin/env bash
# `cmake --install` lays toonstage out as a service (cmake/ToonstageInstall.cmake): installs the
# build into a DESTDIR with --prefix /usr (the package layout) and --prefix /usr/local (CMake's
# default), checks every file is where the unit, systemd and udev look, that the installed
# unit's ExecStart= is the installed daemon, and runs `systemd-analyze verify` on the installed
# unit. Also checks the udev rules never match an interface attribute on a usb_device (udev
# walks parents, and an interface is a child of its device: such a rule can never match).
set -u
build=${1:?usage: check_install.sh BUILD_DIR [BUILT_BINARY...]}
shift
for bin in "$@"; do  # cmake --install needs them built: skip (77) rather than fail
  [ -x "$bin" ] || { echo "install: $bin is not built in this tree: skipped"; exit 77; }
done
fail=0
err() { echo "install: $*"; fail=1; }
tmp=$(mktemp -d /tmp/toonstage-install.XXXXXX)
trap 'rm -rf "$tmp"' EXIT

for prefix in /usr /usr/local; do
  dest="$tmp/root${prefix//\//_}"
  if ! DESTDIR="$dest" cmake --install "$build" --prefix "$prefix" > "$tmp/log" 2>&1; then
    cat "$tmp/log"; err "cmake --install --prefix $prefix failed"; continue
  fi
  root="$dest$prefix"
  for f in bin/toonstaged bin/toonstage; do
    [ -x "$root/$f" ] || err "$prefix: $f is not installed (or not executable)"
  done
  for f in lib/systemd/system/toonstaged.service lib/sysusers.d/toonstage.conf \
           lib/tmpfiles.d/toonstage.conf lib/udev/rules.d/70-toonstage.rules \
           share/toonstage/config/stage-example.yaml share/toonstage/config/marker-sets/cmu-31.yaml \
           share/doc/toonstage/configuration.md; do
    [ -f "$root/$f" ] || err "$prefix: $f is not installed"
  done
  unit="$root/lib/systemd/system/toonstaged.service"
  [ -f "$unit" ] || continue
  exec_start=$(sed -n 's/^ExecStart=\([^ ]*\).*/\1/p' "$unit")
  [ "$exec_start" = "$prefix/bin/toonstaged" ] ||
    err "$prefix: the installed unit runs '$exec_start', not $prefix/bin/toonstaged"
  [ -x "$dest$exec_start" ] || err "$prefix: the unit's ExecStart= $exec_start is not installed"
  doc=$(sed -n 's/^Documentation=file:\/\/\(.*\)/\1/p' "$unit")
  [ -f "$dest$doc" ] || err "$prefix: the unit's Documentation= $doc is not installed"
  # The binary the unit names lives under DESTDIR: verify a copy that names it there.
  if command -v systemd-analyze > /dev/null; then
    mkdir -p "$tmp/verify"
    sed "s|^ExecStart=$exec_start|ExecStart=$dest$exec_start|" "$unit" > "$tmp/verify/toonstaged.service"
    if ! systemd-analyze verify "$tmp/verify/toonstaged.service" > "$tmp/verify.out" 2>&1 ||
       [ -s "$tmp/verify.out" ]; then
      cat "$tmp/verify.out"; err "$prefix: systemd-analyze verify complains about the installed unit"
    fi
  else
    echo "install: systemd-analyze is not installed, verify skipped"
  fi
done

# udev: ATTRS{} walks up from the device; an interface attribute is on a child of the usb_device.
rules=$(dirname "$0")/../../systemd/70-toonstage.rules
if grep -E '^[^#]*ENV\{DEVTYPE\}=="usb_device"' "$rules" | grep -qE 'ATTRS?\{bInterface'; then
  grep -nE '^[^#]*ENV\{DEVTYPE\}=="usb_device".*ATTRS?\{bInterface' "$rules"
  err "a udev rule matches an interface attribute on a usb_device: it can never match"
fi

[ $fail -eq 0 ] && echo "install: binaries, unit, sysusers, tmpfiles, udev rules and docs in place; the unit verifies"
exit $fail
