#!/usr/bin/env bash
# Installs every Debian package toonstage needs to build, test and run its real test peers.
# Idempotent: packages already present are skipped, and nothing is printed when none is missing.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git clang clang-format clang-tidy libclang-rt-14-dev
  # libraries (find_package / pkg-config)
  libeigen3-dev libsuitesparse-dev libopencv-dev libspdlog-dev libfmt-dev
  libusb-1.0-0-dev linux-libc-dev zlib1g-dev libaravis-dev libgpiod-dev
  libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libcpp-httplib-dev libssl-dev
  libsystemd-dev libegl-dev libgles-dev libgl1-mesa-dri libegl-mesa0 liblo-dev libassimp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # runtime test peers
  aravis-tools liblo-tools chromium systemd iproute2 procps curl ffmpeg
  # test data: Assimp's own sample models (rigged glTF 2.0, Collada, FBX) for the character tests
  assimp-testmodels
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing packages: ${missing[*]}" >&2
  echo "install-deps: run as root (or: sudo apt-get install ${missing[*]})" >&2
  exit 1
fi
echo "install-deps: installing ${#missing[@]} package(s): ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
