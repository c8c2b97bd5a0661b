"""Send a shape request to the planner service (pinarray-plan --serve) and print the plan it
publishes for the daemon.

usage: PYTHONPATH=<build>/lcmtypes/python python send_shape.py [--method mp] [--rows 4 --cols 4]
"""
import argparse  # options
import sys  # exit
import time  # utime, timeout

import lcm  # LCM bindings
import numpy as np  # the shape

from pinarray import plan_t, shape_request_t  # generated LCM types


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--method", default="mp")
    ap.add_argument("--rows", type=int, default=4)
    ap.add_argument("--cols", type=int, default=4)
    ap.add_argument("--terms", type=int, default=8)
    ap.add_argument("--url", default="", help="LCM URL (default: LCM's own)")
    ap.add_argument("--timeout", type=float, default=5.0)
    a = ap.parse_args()

    y, x = np.divmod(np.arange(a.rows * a.cols), a.cols)
    z = 2.0 * x**2 + 3.0 * y**2 - 3.0 * x * y  # the paper's parabola
    req = shape_request_t()
    req.utime = int(time.time() * 1e6)
    req.version = shape_request_t.VERSION
    req.request_id = int(time.time())
    req.rows, req.cols = a.rows, a.cols
    req.num_heights = a.rows * a.cols
    req.heights = [float(v) for v in z]
    req.normalization = shape_request_t.NORM_PAPER
    req.method = a.method
    req.max_terms = a.terms
    req.target_error = 0.0
    req.display = plan_t.DISPLAY_PROGRESSIVE

    lc = lcm.LCM(a.url) if a.url else lcm.LCM()
    got = []  # parts of our plan: mp, mp2d and rbf plans are streamed (first_item, more)

    def on_plan(ch, data):
        p = plan_t.decode(data)
        if p.plan_id == req.request_id:
            got.append(p)

    lc.subscribe("PINARRAY_PLAN", on_plan)
    lc.publish("PINARRAY_SHAPE", req.encode())
    end = time.time() + a.timeout
    while (not got or got[-1].more) and time.time() < end:
        lc.handle_timeout(100)
    if not got or got[-1].more:
        print("no (complete) plan came back (is `pinarray-plan --serve` running?)", file=sys.stderr)
        return 1
    items = [it for p in got for it in p.items]
    p = got[0]
    print(f"plan {p.plan_id} from '{p.source}': {len(items)} frames for {p.rows}x{p.cols}"
          f" in {len(got)} part(s)")
    for it in items:
        print(f"  kind {it.kind} node {it.node} replace {bool(it.replace)} fields {list(it.field)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
