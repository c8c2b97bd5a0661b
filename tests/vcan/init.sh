#!/bin/sh
# PID 1 of the vcan test VM (dash; busybox for the tools): mounts, loads the CAN modules, brings up lo with a
# multicast route and vcan0/vcan1, runs the smoke check and every test, prints the summary, powers off.
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
export HOME=/root TMPDIR=/tmp LANG=C.UTF-8 GTEST_COLOR=no
mount -t devtmpfs dev /dev
# The initramfs has no /dev/console node (making one needs root on the host); reopen it now.
exec </dev/console >/dev/console 2>&1
mount -t proc proc /proc
mount -t sysfs sys /sys
mkdir -p /dev/shm /dev/pts /run
mount -t tmpfs shm /dev/shm
mount -t devpts devpts /dev/pts
mount -t tmpfs run /run
chmod 1777 /tmp /dev/shm
hostname vcan-vm
. /vcan/config # BUILD_DIR TEST_TIMEOUT BENCH SHELL_AFTER
echo "vcan: init at $(cut -d' ' -f1 /proc/uptime) s uptime, kernel $(uname -r), $(nproc) cpu"

halt_vm() {
  sync
  poweroff -f
  sleep 10 # poweroff -f does not return; should it, panic=-1 ends qemu when init exits
  exit 1
}
setup_failed() {
  echo "vcan: setup failed: $*"
  echo "vcan: 0 passed, 1 failed"
  halt_vm
}

while read -r mod; do
  insmod "$mod" || setup_failed "insmod $mod"
done </vcan/modules
# LCM (udpm, ttl=0) refuses to start without a multicast route; loopback is the only link here.
ip link set lo up || setup_failed "ip link set lo up"
ip route add 224.0.0.0/4 dev lo || setup_failed "multicast route on lo"
for i in vcan0 vcan1; do
  ip link add dev "$i" type vcan || setup_failed "ip link add dev $i type vcan"
  ip link set "$i" up || setup_failed "ip link set $i up"
done
export PINARRAY_VCAN=vm PINARRAY_BUILD_DIR="$BUILD_DIR" PINARRAY_VCAN_IFACES="vcan0 vcan1"

/vcan/run-tests.sh /vcan/tests.txt "$TEST_TIMEOUT" /tmp/vcan-logs
if [ "$BENCH" = 1 ]; then
  while IFS= read -r b; do
    [ -n "$b" ] || continue
    echo "vcan: BENCH $b"
    timeout -s TERM -k 5 "$TEST_TIMEOUT" "$b" </dev/null || echo "vcan: BENCH FAILED $b ($?)"
  done </vcan/benches.txt
fi
echo "vcan: done at $(cut -d' ' -f1 /proc/uptime) s uptime"
if [ "$SHELL_AFTER" = 1 ]; then
  echo "vcan: shell (exit or Ctrl-D powers off)"
  # dash, not busybox ash: ash would run its own ip applet instead of iproute2's.
  PS1='vcan-vm# ' setsid cttyhack /usr/bin/dash -i # a path: busybox would exec its own sh
fi
halt_vm
