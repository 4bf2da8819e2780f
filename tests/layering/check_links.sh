#!/usr/bin/env bash
# Checks the target link graph recorded at configure time (one "target: libs..." line each):
# a core library links no drivers/sim/host library; a driver library links no sim/host library;
# a sim library links neither the drivers' factory of real backends nor a real backend's device
# library (Aravis, libgpiod): the host's factory picks real or simulated.
set -u
record=${1:?usage: check_links.sh layering-links.txt}
[ -s "$record" ] || { echo "layering: no link record at $record"; exit 2; }
fail=0
while IFS=: read -r target libs; do
  case "$target" in
    toonstage_core_*) bad='toonstage_(drivers|sim|host|cli)' ;;
    toonstage_drivers*) bad='toonstage_(sim|host|cli)' ;;
    toonstage_sim*) bad='(toonstage_(host|cli|drivers_factory)|PkgConfig::(ARAVIS|LIBGPIOD))' ;;
    *) continue ;;
  esac
  for lib in $libs; do
    if [[ "$lib" =~ ^$bad ]]; then
      echo "layering: $target links $lib"; fail=1
    fi
  done
done < "$record"
[ $fail -eq 0 ] && echo "layering: link graph follows the rules ($(wc -l < "$record") targets)"
exit $fail
