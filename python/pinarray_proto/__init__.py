"""pinarray_proto: the pinarray CAN frame layout in Python, generated from protocol.h (not copied).

    import pinarray_proto as pp
    enc = pp.encode("T_RBF", {"A": 16384, "W": 8192, "DX": 96, "DY": 144})
    dec = pp.decode(enc.id, enc.dlc, enc.data)

The layout comes from layout.json, which tools/protocol/gen_protocol writes from the header's
X-macro tables; the LCM types are the separate package `pinarray` (lcm-gen).
"""
from . import codec, hashing as _hash, layout as _layout
from .codec import Decoded, Encoded, FrameError  # noqa: F401

LAYOUT = _layout.load()


def decode(can_id, dlc, data, layout=LAYOUT):
    return codec.decode(layout, can_id, dlc, data)


def encode(kind, fields=None, node=0, replace=False, layout=LAYOUT):
    return codec.encode(layout, kind, fields, node, replace)


def physical(kind, fields, layout=LAYOUT):
    return codec.physical(layout, kind, fields)


def item_fields(kind, fields, layout=LAYOUT):
    return codec.item_fields(layout, kind, fields)


def dbc_frame_id(can_id, layout=LAYOUT):
    return codec.dbc_frame_id(layout, can_id)


def layout_hash(layout=LAYOUT):
    return _hash.layout_hash(layout)


def lcm_layout_hash(layout=LAYOUT):
    """PA_LAYOUT_HASH as plan_t.layout_hash / command_t.layout_hash carry it (int32 bits)."""
    h = layout.layout_hash & 0xFFFFFFFF
    return h - (1 << 32) if h >= (1 << 31) else h


def firmware_matches(heartbeat_fields, layout=LAYOUT):
    return _hash.firmware_matches(layout, heartbeat_fields)


header_constants = _hash.header_constants
