#!/bin/sh
# Runs every test program of a list (one absolute path a line) with a timeout, in its own
# directory, and prints `vcan: PASS|FAIL <path>` per test and the summary `vcan: N passed, N failed`.
# Shared by the VM's /init and `run.sh --native`; POSIX sh only (dash in the VM, as on Debian).
#
# usage: run-tests.sh <list> <timeout-seconds> <log-dir>
# A GoogleTest program that skips tests counts as failed (PINARRAY_VCAN_ALLOW_SKIP=1 relaxes
# this): here AF_CAN, vcan0 and vcan1 exist, so a skip would hide a test that did not run.
set -u
list=$1
limit=$2
logs=$3
mkdir -p "$logs"

uptime_cs() { # monotonic centiseconds since boot, from /proc/uptime ("123.45 ...")
  read -r up _ </proc/uptime
  echo $((${up%.*} * 100 + 1${up#*.} - 100)) # "1" prefix: "07" is not octal
}
secs() { # centiseconds -> "s.cc"
  printf '%d.%02d' "$(($1 / 100))" "$(($1 % 100))"
}

passed=0
failed=0
n=0
while IFS= read -r t || [ -n "$t" ]; do
  case "$t" in '' | '#'*) continue ;; esac
  n=$((n + 1))
  log="$logs/$n.log"
  echo "vcan: RUN $t"
  rm -f "$log.timeout"
  t0=$(uptime_cs)
  # Its own session and process group (setsid execs in place: a background child of a shell
  # without job control is no group leader), so a timeout or a leftover daemon is killed whole.
  # Output goes to a file, not a pipe: a stray grandchild holding a pipe would block us.
  (cd "$(dirname "$t")" && exec setsid "$t" </dev/null >"$log" 2>&1) &
  pid=$!
  (
    i=0
    while [ "$i" -lt $((limit * 5)) ] && kill -0 "$pid" 2>/dev/null; do
      sleep 0.2
      i=$((i + 1))
    done
    if kill -0 "$pid" 2>/dev/null; then
      : >"$log.timeout"
      kill -s TERM -- "-$pid" 2>/dev/null
      i=0
      while [ "$i" -lt 25 ] && kill -0 -- "-$pid" 2>/dev/null; do
        sleep 0.2
        i=$((i + 1))
      done
      kill -s KILL -- "-$pid" 2>/dev/null
    fi
  ) >/dev/null 2>&1 &
  watchdog=$!
  wait "$pid"
  rc=$?
  wait "$watchdog"
  if kill -s KILL -- "-$pid" 2>/dev/null; then
    echo "vcan: note: $t left processes running; killed them" >>"$log"
  fi
  cat "$log"
  dt=$(($(uptime_cs) - t0))
  why=""
  if [ "$rc" -ne 0 ]; then
    if [ -e "$log.timeout" ]; then
      why="timed out after ${limit} s"
    else
      why="exit status $rc"
    fi
  elif [ "${PINARRAY_VCAN_ALLOW_SKIP:-0}" != 1 ] && grep -q '^\[  SKIPPED \]' "$log"; then
    skipped=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) tests*,.*/\1/p' "$log")
    why="${skipped:-some} test(s) skipped where AF_CAN exists"
  fi
  if [ -z "$why" ]; then
    passed=$((passed + 1))
    echo "vcan: PASS $t ($(secs "$dt") s)"
  else
    failed=$((failed + 1))
    echo "vcan: FAIL $t ($(secs "$dt") s): $why"
  fi
done <"$list"
echo "vcan: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
