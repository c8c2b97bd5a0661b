#!/bin/sh
# ctest fixture: LCM's udpm needs a route for 239.255.76.67. Use the existing one (default route)
# if there is one; else, as root, route multicast over loopback (and say so); else fail clearly.
set -eu
group=${1:-239.255.76.67}
if ip route get "$group" >/dev/null 2>&1; then
  echo "multicast route for $group: $(ip route get "$group" | head -n 1)"
  exit 0
fi
if [ "$(id -u)" = 0 ]; then
  ip route add 224.0.0.0/4 dev lo
  echo "no route for $group: added 224.0.0.0/4 dev lo (stays until reboot)"
  exit 0
fi
echo "no route for multicast group $group and not root: run 'ip route add 224.0.0.0/4 dev lo'" >&2
exit 1
