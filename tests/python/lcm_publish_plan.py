"""Publishes a plan_t (the generated Python LCM type) and the frames pinarray_proto makes of it.

Run by test_lcm_plan (C++), which subscribes first:
    lcm_publish_plan.py --url udpm://239.255.76.67:7731?ttl=0 --channel PLAN_x --expect EXPECT_x
The plan holds items of every frame kind (range edges, random fields, nodes, replace flags);
the expectation (JSON on its own channel) lists each item's frame as pinarray_proto encodes it.
"""
import argparse  # ArgumentParser
import json  # json.dumps
import random  # random.Random: seeded, the plan is the same every run
import sys  # sys.exit
import time  # time.sleep, time.time

import lcm  # lcm.LCM
import pinarray  # the lcm-gen package: plan_t, plan_item_t
import pinarray_proto  # encode, item_fields, LAYOUT


def plan_items(rng):
    layout = pinarray_proto.LAYOUT
    items = []
    for k in layout.kinds:
        cases = [{f.name: f.lo for f in k.fields}, {f.name: f.hi for f in k.fields}]
        cases += [{f.name: rng.randint(f.lo, f.hi) for f in k.fields} for _ in range(3)]
        for i, fields in enumerate(cases):
            node = 0 if layout.is_term(k) else rng.choice([0, 1, 63, 127])
            replace = layout.is_term(k) and i % 2 == 1
            items.append((k, fields, node, replace))
    return items


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", required=True)
    ap.add_argument("--channel", required=True)
    ap.add_argument("--expect", required=True, help="channel for the expected frames (JSON)")
    ap.add_argument("--repeat", type=int, default=5, help="publish this often, 50 ms apart")
    args = ap.parse_args()

    rng = random.Random(7731)
    plan = pinarray.plan_t()
    plan.utime = int(time.time() * 1e6)
    plan.version = pinarray.plan_t.VERSION
    plan.layout_hash = pinarray_proto.lcm_layout_hash()
    plan.plan_id = 0x1234567890
    plan.source = "tests/python/lcm_publish_plan.py"
    plan.display = pinarray.plan_t.DISPLAY_LATCHED
    plan.clear_first = True
    plan.rows, plan.cols = 16, 16
    plan.t_msg_s = 0.001
    plan.start_utime = plan.utime + 250000
    plan.addressing = pinarray.plan_t.ADDRESS_MODULE
    plan.first_item = 0  # a whole plan, not a streamed part
    plan.more = False
    expect = {"start_utime": plan.start_utime}
    expect.update({"plan_id": plan.plan_id, "source": plan.source, "items": []})
    for k, fields, node, replace in plan_items(rng):
        it = pinarray.plan_item_t()
        it.kind = k.kind
        it.node = node
        it.replace = replace
        it.field = pinarray_proto.item_fields(k.name, fields)
        plan.items.append(it)
        enc = pinarray_proto.encode(k.name, fields, node=node, replace=replace)
        if enc.status != "OK":
            sys.exit("pinarray_proto could not encode %s %s: %s" % (k.name, fields, enc.status))
        expect["items"].append({"kind": k.name, "node": node, "replace": replace,
                                "field": it.field, "id": enc.id, "dlc": enc.dlc,
                                "data": list(enc.data)})
    plan.num_items = len(plan.items)

    lc = lcm.LCM(args.url)
    for _ in range(args.repeat):  # UDP: the receiver takes the first copy that arrives
        lc.publish(args.expect, json.dumps(expect).encode())
        lc.publish(args.channel, plan.encode())
        time.sleep(0.05)
    return 0


if __name__ == "__main__":
    sys.exit(main())
