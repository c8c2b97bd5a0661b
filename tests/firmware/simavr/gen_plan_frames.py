"""Writes the term frames of real plans (pinarray-plan, 16x16) for the simavr stream test.

    PYTHONPATH=python .venv/bin/python tests/firmware/simavr/gen_plan_frames.py \
        build-firmware/planners/pinarray-plan tests/firmware/simavr/data/plan16x16.frames

One frame per line, "id dlc b0 .. b7" in hex: the C test reads it with fscanf, no JSON.
"""
import json  # json.loads: pinarray-plan --report json
import subprocess  # subprocess.run: the planner CLI
import sys  # sys.argv

import pinarray_proto as pp  # pp.encode: the layout's own codec

PLANS = [("parabola", "dct2d"), ("peak", "mp"), ("checkers", "dct2d"), ("random", "mp")]


def main():
    plan_exe, out = sys.argv[1], sys.argv[2]
    lines = []
    for shape, method in PLANS:
        cmd = [plan_exe, "--shape", shape, "--size", "16x16", "--seed", "7", "--method", method,
               "--report", "json"]
        rep = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
        terms = rep["methods"][method]["terms"]
        lines.append("# %s: %d terms" % (" ".join(cmd[1:]), len(terms)))
        for t in terms:
            e = pp.encode(t["kind"], t["fields"], t.get("node", 0), t.get("replace", False))
            if e.status not in ("OK", "SATURATED"):
                raise SystemExit("cannot encode %s: %s" % (t, e.status))
            lines.append("%03x %d %s" % (e.id, e.dlc, " ".join("%02x" % b for b in e.data)))
    with open(out, "w") as f:
        f.write("# term frames of 16x16 plans, written by tests/firmware/simavr/gen_plan_frames.py\n")
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
