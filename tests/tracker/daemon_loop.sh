#!/bin/sh
# The whole loop through the real daemon: pinarrayd --bus sim (its simulated bus and pa_core
# modules, array_state_t at 120 Hz) <- LCM plans <- pinarray-tracker (sim camera rendering the
# daemon's heights) ; on a private LCM channel prefix so nothing else running is disturbed.
# usage: daemon_loop.sh <pinarrayd> <pinarray-tracker>
set -eu
D=$1
T=$2
P="TRKTEST$$_"
CFG=$(mktemp)
printf '[array]\nrows = 11\ncols = 11\n[lcm]\narray_hz = 120.0\n' > "$CFG"
"$D" --bus sim -c "$CFG" --no-realtime --prefix "$P" &
DPID=$!
trap 'kill $DPID 2>/dev/null; rm -f "$CFG"' EXIT
sleep 0.5
# 11x11 array (one bus holds 127 nodes), rect 5x4 modules at 10 cm/s: 2 loops in 10 s. Real
# time on a shared machine: the bound is loose (the lock-step tests hold the precise numbers);
# what this proves is the loop through pinarrayd works and keeps the ball on the path.
"$T" run --camera sim --surface daemon --rows 11 --cols 11 --path rect:5,4 --prefix "$P" \
  --duration 10 --quiet --expect-rms 0.6
