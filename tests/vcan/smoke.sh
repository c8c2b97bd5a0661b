#!/bin/sh
# The harness's own check before any project test: can-utils move real frames over vcan0
# (cansend -> candump, a 100-frame cangen burst -> candump, in order, none lost).
set -u
tmp=${TMPDIR:-/tmp}/vcan-smoke.$$
fail() {
  echo "smoke: FAIL: $*"
  exit 1
}

# 1. One frame. candump binds asynchronously, so resend until it has caught one (-n 1).
candump -L -n 1 -T 10000 vcan0,123:7FF >"$tmp.one" 2>&1 &
dump=$!
i=0
while kill -0 "$dump" 2>/dev/null && [ "$i" -lt 50 ]; do
  cansend vcan0 123#DEADBEEF01 || fail "cansend"
  sleep 0.1
  i=$((i + 1))
done
wait "$dump" || fail "candump exited with $? ($(cat "$tmp.one"))"
grep -q ' vcan0 123#DEADBEEF01$' "$tmp.one" || fail "candump saw: $(cat "$tmp.one")"
echo "smoke: cansend -> candump ok"

# 2. A burst between two markers: resend 7F0 until candump shows it (it is listening), send
# 100 frames, then 7F1; once 7F1 is in the file every burst frame is too (one FIFO path).
candump -L vcan0,42A:7FF,7F0:7FF,7F1:7FF >"$tmp.burst" 2>&1 &
dump=$!
i=0
until grep -q ' vcan0 7F0#' "$tmp.burst" 2>/dev/null; do
  [ "$i" -lt 100 ] || fail "candump never became ready"
  cansend vcan0 7F0#01 || fail "cansend"
  sleep 0.1
  i=$((i + 1))
done
cangen vcan0 -n 100 -g 0 -p 100 -I 42A -L 1 -D i || fail "cangen"
cansend vcan0 7F1#02 || fail "cansend"
i=0
until grep -q ' vcan0 7F1#02$' "$tmp.burst" 2>/dev/null; do
  [ "$i" -lt 100 ] || fail "candump never showed the end marker"
  sleep 0.05
  i=$((i + 1))
done
kill "$dump"
wait "$dump" 2>/dev/null
n=$(grep -c ' vcan0 42A#' "$tmp.burst")
[ "$n" -eq 100 ] || fail "candump got $n of 100 cangen frames"
# -D i: data byte 00, 01, ... 63 in sending order.
expect=0
for d in $(sed -n 's/.* vcan0 42A#\(..\)$/\1/p' "$tmp.burst"); do
  [ "$((0x$d))" -eq "$expect" ] || fail "frame $expect carried $d (reordered or lost)"
  expect=$((expect + 1))
done
echo "smoke: cangen burst of 100 -> candump ok"
rm -f "$tmp.one" "$tmp.burst"
