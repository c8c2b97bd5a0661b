#!/usr/bin/env python3
"""End-to-end on the simulated bus: real pinarrayd, real LCM UDP multicast (ttl=0, a port of its
own), the Python client sends plans and checks counters and module heights; SIGTERM exits 0."""
import os
import random
import signal
import subprocess
import sys
import time

pinarrayd, send_plan = sys.argv[1], sys.argv[2]
port = random.Random(os.getpid() ^ int(time.time() * 1e6)).randrange(20000, 60000)
url = "udpm://239.255.76.67:%d?ttl=0" % port
prefix = "E2E%d_" % port
daemon = subprocess.Popen([pinarrayd, "--bus", "sim", "--rows", "4", "--cols", "4", "--lcm-url", url,
                           "--prefix", prefix, "--no-realtime", "--t-msg", "0.002"],
                          stderr=subprocess.PIPE, text=True)
failed = []
try:
    runs = [("rbf", "progressive", []), ("dct2d", "latched", []), ("sequential", "progressive", []),
            ("rbf", "progressive", ["--bad"]), ("rbf", "progressive", ["--skew"])]
    for i, (shape, display, extra) in enumerate(runs):
        cmd = [sys.executable, send_plan, "--lcm-url", url, "--prefix", prefix, "--shape", shape,
               "--display", display, "--plan-id", str(100 + i), "--timeout", "8"] + (extra or ["--check"])
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
        print("$ send_plan.py --shape %s --display %s %s -> %d\n%s%s" % (shape, display, " ".join(extra),
              r.returncode, r.stdout, r.stderr))
        if r.returncode != 0:
            failed.append(shape + " " + display + " " + " ".join(extra))
finally:
    daemon.send_signal(signal.SIGTERM)
    try:
        rc = daemon.wait(timeout=5)
    except subprocess.TimeoutExpired:
        daemon.kill()
        rc = -999
    err = daemon.stderr.read()
print("pinarrayd exit %d; stderr:\n%s" % (rc, err))
if rc != 0:
    failed.append("daemon exit code %d" % rc)
if "rejected: item 0 (T_RBF): A = 40000" not in err:
    failed.append("the bad plan's rejection was not logged")
if "rejected: plan made for frame layout 0x" not in err:
    failed.append("the skewed plan's rejection (layout hash) was not logged")
if failed:
    print("FAILED: " + "; ".join(failed))
    sys.exit(1)
print("e2e ok")
