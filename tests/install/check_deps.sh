#!/usr/bin/env bash
# scripts/install-deps.sh installs every Debian package the configure step asks for (each
# toonstage_find_package / toonstage_pkg_check names its package), and no library package the
# build no longer uses (each -dev package is named by the CMake files or listed below with why);
# every pkg-config module checked for is linked, and every find_package names its package.
set -u
root=${1:?usage: check_deps.sh REPO_ROOT}
cd "$root" || exit 2
fail=0
deps=scripts/install-deps.sh
installed=$(sed -n '/^packages=(/,/^)/p' "$deps" | sed 's/#.*//' | tr -s ' \t' '\n' | grep -v '^packages=(\|^)$\|^$')
files=$(find cmake core drivers sim firmware-host tests -name CMakeLists.txt -o -name '*.cmake'; echo CMakeLists.txt)
# toonstage_find_package(NAME PACKAGE ...), toonstage_pkg_check(VAR MODULE PACKAGE), and the
# "install the Debian package 'X'" of the hand-written checks.
needed=$( (grep -hoE '^[[:space:]]*toonstage_find_package\([^)]*\)' $files | awk '{print $2}'
           grep -hoE '^[[:space:]]*toonstage_pkg_check\([^)]*\)' $files | awk '{print $3}'
           grep -hoE "Debian package '[^'$]+'" $files | grep -v '\$' | sed "s/.*'\(.*\)'/\1/") |
         tr -d ')' | sort -u)
for p in $needed; do
  grep -qx "$p" <<< "$installed" || { echo "deps: CMake needs '$p', install-deps.sh does not install it"; fail=1; }
done
# Every pkg-config check is linked somewhere (else its package is installed for nothing).
for var in $(grep -hoE '^[[:space:]]*toonstage_pkg_check\([A-Z0-9_]+' $files | sed 's/.*(//'); do
  grep -q "PkgConfig::$var\b" $files ||
    { echo "deps: pkg-config module $var is checked for but nothing links PkgConfig::$var"; fail=1; }
done
# Every find_package goes through toonstage_find_package (which names the Debian package).
hits=$(grep -nE '^[[:space:]]*find_package\(' $files | grep -vF 'find_package(${name} ${ARGN} QUIET)')
[ -z "$hits" ] || { echo "deps: find_package without its Debian package (use toonstage_find_package):"; echo "$hits"; fail=1; }
# -dev packages not named by a find call, and why they are installed.
extra='linux-libc-dev libfmt-dev libgmock-dev libclang-rt-14-dev libssl-dev'
# linux-libc-dev: linux/videodev2.h, linux/gpio.h; libfmt-dev: spdlog's formatting headers;
# libgmock-dev: GTest::gmock; libclang-rt-14-dev: the fuzz build's libFuzzer;
# libssl-dev: cpp-httplib's TLS headers.
for p in $(grep -- '-dev$' <<< "$installed"); do
  grep -qx "$p" <<< "$needed" && continue
  grep -qw -- "$p" <<< "$extra" && continue
  echo "deps: install-deps.sh installs '$p', which nothing in the build uses"; fail=1
done
[ $fail -eq 0 ] && echo "deps: install-deps.sh matches the configure step's packages"
exit $fail
