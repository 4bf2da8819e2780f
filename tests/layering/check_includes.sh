#!/usr/bin/env bash
# The layer rules of docs/architecture.md, checked on every #include of the tree:
#   core/          includes only core/ (and no device, socket or server library)
#   drivers/       includes core/ and drivers/
#   sim/           includes core/, drivers/ and sim/, but no real backend's device class or the
#                  drivers' factory: real devices are built in drivers/factory, simulated ones
#                  in sim/stage, and only firmware-host/daemon/device_factory chooses
#   firmware-host/ may include everything
set -u
root=${1:?usage: check_includes.sh REPO_ROOT}
cd "$root" || exit 2
fail=0
check() {  # layer, forbidden project prefixes (regex), forbidden system headers (regex)
  local layer=$1 bad_project=$2 bad_system=$3 hits
  [ -d "$layer" ] || return 0
  hits=$(grep -rnE --include='*.hpp' --include='*.cpp' --include='*.h' \
           "^[[:space:]]*#[[:space:]]*include[[:space:]]*\"(${bad_project})/" "$layer")
  if [ -n "$hits" ]; then
    echo "layering: $layer/ must not include ($bad_project):"; echo "$hits"; fail=1
  fi
  if [ -n "$bad_system" ]; then
    hits=$(grep -rnE --include='*.hpp' --include='*.cpp' --include='*.h' \
             "^[[:space:]]*#[[:space:]]*include[[:space:]]*<(${bad_system})" "$layer")
    if [ -n "$hits" ]; then
      echo "layering: $layer/ must not use device, socket or server libraries:"; echo "$hits"; fail=1
    fi
  fi
}
check core 'drivers|sim|firmware-host' \
  'sys/socket\.h|netinet/|arpa/inet\.h|libusb|gpiod\.h|arv\.h|linux/videodev2\.h|libv4l2\.h|httplib\.h|lo/lo|systemd/'
check drivers 'sim|firmware-host' 'httplib\.h|lo/lo|systemd/'
check sim 'firmware-host' ''
# Headers of real backends that sim/ must not construct (the seams they expose to the emulations,
# v4l2_syscalls.hpp and usb_transport.hpp's UsbApi, stay allowed outside sim/stage).
real_backends='drivers/factory/|drivers/cameras/v4l2/v4l2_camera\.hpp|drivers/cameras/aravis/'
real_backends+='|drivers/sync/libgpiod'
hits=$(grep -rnE --include='*.hpp' --include='*.cpp' --include='*.h' \
         "^[[:space:]]*#[[:space:]]*include[[:space:]]*\"(${real_backends})" sim)
hits+=${hits:+$'\n'}$(grep -rnE --include='*.hpp' --include='*.cpp' --include='*.h' \
          "^[[:space:]]*#[[:space:]]*include[[:space:]]*\"drivers/markers/hub/usb_transport\.hpp" \
          sim/stage 2>/dev/null)
if [ -n "$hits" ]; then
  echo "layering: sim/ must not build real backends (drivers/factory does):"; echo "$hits"; fail=1
fi
[ $fail -eq 0 ] && echo "layering: includes follow the rules"
exit $fail
