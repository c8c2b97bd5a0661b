"""Decode candump output: python -m pinarray_proto.candump [--dbc docs/pinarray.dbc] [LOG].

Without --dbc frames are decoded by pinarray_proto (with rejection reasons); with --dbc by
cantools, looking node-addressed frames up by their node-0 identifier (dbc_frame_id).
"""
import argparse  # ArgumentParser
import sys  # sys.stdin, sys.stdout

import cantools  # cantools.database.load_file
import cantools.logreader  # Parser: every candump output format

from . import LAYOUT, codec


def describe(frame, db=None, layout=LAYOUT):
    data = bytes(frame.data)
    head = "%03X#%s" % (frame.frame_id, data.hex().upper())
    if frame.is_extended_frame:
        return head + "  not pinarray (extended identifier)"
    if db is not None:
        try:
            msg = db.get_message_by_frame_id(codec.dbc_frame_id(layout, frame.frame_id))
            sig = msg.decode(data, decode_choices=True)
        except (KeyError, ValueError, cantools.database.errors.DecodeError) as e:
            return head + "  not in the DBC: %s" % e
        node = "" if msg.frame_id == frame.frame_id else " node=%d" % (frame.frame_id & 0x7F)
        return head + "  %s%s %s" % (msg.name, node, " ".join("%s=%s" % kv for kv in sig.items()))
    dec = codec.decode(layout, frame.frame_id, len(data), data)
    if not dec.ok:
        return head + "  REJECTED %s" % dec.status
    k = layout.kind(dec.kind)
    parts = [dec.kind]
    if not layout.is_term(k):
        parts.append("node=%d" % dec.node)
    if dec.replace:
        parts.append("replace")
    for f in k.fields:
        raw = dec.fields[f.name]
        parts.append("%s=%s%s" % (f.name, "%.10g" % (raw * f.scale), f.unit and " " + f.unit))
    return head + "  " + " ".join(parts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", nargs="?", type=argparse.FileType("r"), default=sys.stdin)
    ap.add_argument("--dbc", help="decode with cantools and this DBC instead")
    args = ap.parse_args(argv)
    db = cantools.database.load_file(args.dbc) if args.dbc else None
    for frame in cantools.logreader.Parser(args.log):
        print(describe(frame, db))
    return 0


if __name__ == "__main__":
    sys.exit(main())
