#!/usr/bin/env python3
"""The sending thread's period error next to cyclictest's wake-up latency, same run, same host.

    python3 tests/daemon/bench_vs_cyclictest.py build/tests/daemon/bench_daemon [--rounds 2]

For each load (idle; stress-ng --cpu 2, one hog per core) and each T_msg (5 ms: 1000 frames,
1 ms: 5000 frames): cyclictest (Debian's rt-tests) at the sender's SCHED_FIFO priority (50),
interval T_msg and the same number of loops, mlockall, /dev/cpu_dma_latency 0 (cyclictest's
default, as the daemon's PM QoS request); then bench_daemon --only period (the scheduler on the
simulated bus, |interval - T_msg| between consecutive frames). cyclictest reports how late each
wake-up was; the period error of two consecutive frames is the difference of two such delays, so
its percentiles sit at or under the latency's for the same host. Prints a Markdown table.
Not a test: times on this VM are the host's; the ratio in the same run is the figure.
"""
import argparse  # ArgumentParser
import os  # os.unlink
import re  # re.search
import subprocess  # run, Popen
import tempfile  # mkstemp
import time  # sleep


def percentiles(hist, overflow, total):
    """p50, p99 from cyclictest's histogram (us -> count); overflows count as past the end."""
    out = []
    for q in (0.50, 0.99):
        need, seen = q * total, 0
        val = None
        for us in sorted(hist):
            seen += hist[us]
            if seen >= need:
                val = us
                break
        out.append(val if val is not None else float("inf") if overflow else max(hist))
    return out


def cyclictest(interval_us, loops, prio):
    fd, path = tempfile.mkstemp(suffix=".hist")
    os.close(fd)
    try:
        r = subprocess.run(["cyclictest", "-m", "-q", "-t", "1", "-p", str(prio), "-i", str(interval_us),
                            "-l", str(loops), "-h", "20000", "--histfile=" + path],
                           capture_output=True, text=True, check=True)
        hist, overflow, mx = {}, 0, None
        with open(path) as f:
            for line in f:
                m = re.match(r"^(\d+)\s+(\d+)\s*$", line)
                if m and int(m.group(2)):
                    hist[int(m.group(1))] = int(m.group(2))
                m = re.match(r"^# Histogram Overflows:\s+(\d+)", line)
                if m:
                    overflow = int(m.group(1))
                m = re.match(r"^# Max Latencies:\s+(\d+)", line)
                if m:
                    mx = int(m.group(1))
        total = sum(hist.values()) + overflow
        p50, p99 = percentiles(hist, overflow, total)
        return p50, p99, mx if mx is not None else max(hist), r.stdout.strip()
    finally:
        os.unlink(path)


def ours(bench):
    r = subprocess.run([bench, "--only", "period"], capture_output=True, text=True, check=True)
    got = {}
    for line in r.stdout.splitlines():
        m = re.search(r"period T_msg (\d+) ms, (\d+) intervals, SCHED_FIFO (\w+).*p50 ([\d.]+) us, "
                      r"p99 ([\d.]+) us, max ([\d.]+) us; deadline misses (\d+)", line)
        if m:
            got[int(m.group(1))] = dict(rt=m.group(3), p50=float(m.group(4)), p99=float(m.group(5)),
                                        max=float(m.group(6)), misses=int(m.group(7)))
    return got


def load1():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench_daemon")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--prio", type=int, default=50, help="the daemon's rt_priority (default 50)")
    args = ap.parse_args()
    rows = []
    for load in ("idle", "stress-ng --cpu 2"):
        for rnd in range(args.rounds):
            hog = None
            if load != "idle":
                hog = subprocess.Popen(["stress-ng", "--cpu", "2", "--timeout", "600s"],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                time.sleep(2)
            try:
                ct = {5: cyclictest(5000, 1000, args.prio), 1: cyclictest(1000, 5000, args.prio)}
                us = ours(args.bench_daemon)
                la = load1()
            finally:
                if hog:
                    hog.terminate()
                    hog.wait()
            for t in (5, 1):
                o, c = us[t], ct[t]
                rows.append((load, rnd + 1, la, t, o, c))
    print("| load | round | load avg | T_msg | pinarrayd period error p50 / p99 / max (us) | misses "
          "| cyclictest latency p50 / p99 / max (us) | p99 ratio (goal <= 1.5) |")
    print("|---|---|---|---|---|---|---|---|")
    for load, rnd, la, t, o, c in rows:
        ratio = o["p99"] / c[1] if c[1] else float("inf")
        print("| %s | %d | %.1f | %d ms | %.1f / %.1f / %.1f | %d | %d / %d / %d | %.2f |" % (
            load, rnd, la, t, o["p50"], o["p99"], o["max"], o["misses"], c[0], c[1], c[2], ratio))


if __name__ == "__main__":
    main()
