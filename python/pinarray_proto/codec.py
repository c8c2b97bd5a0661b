"""Encode and decode pinarray CAN frames exactly as pa_encode/pa_decode do (firmware/src/protocol.c)."""
from dataclasses import dataclass, field  # dataclass


class FrameError(ValueError):
    """A call that cannot describe a CAN frame at all (not a decode rejection)."""


@dataclass
class Decoded:
    status: str  # "OK" or a rejection: ERR_ID, ERR_DLC, ERR_OPCODE, ERR_RESERVED, ERR_RANGE
    kind: str = "NONE"
    node: int = 0
    replace: bool = False
    fields: dict = field(default_factory=dict)  # raw values by name (OK only)

    @property
    def ok(self):
        return self.status == "OK"


@dataclass
class Encoded:
    status: str  # "OK", "SATURATED" or "ERR_KIND"
    id: int = 0
    dlc: int = 0
    data: bytes = bytes(8)
    clamped: list = field(default_factory=list)  # names of the fields that were clamped


def _used_bits(layout, kind):
    """Bit mask (over the 64 data bits) of everything a kind uses; the rest is reserved."""
    used = 0xFF if layout.has_opcode(kind) else 0
    for f in kind.fields:
        used |= ((1 << f.width) - 1) << f.start
    return used


def _raw(f, bits):
    if f.signed and bits & (1 << (f.width - 1)):
        return bits - (1 << f.width)
    return bits


def decode(layout, can_id, dlc, data):
    """Decode a frame; data may be shorter than 8 bytes (missing bytes are 0). Total like pa_decode."""
    data = bytes(data)
    if len(data) > 8:
        raise FrameError("CAN data has at most 8 bytes, got %d" % len(data))
    data = data.ljust(8, b"\0")
    fc_ = layout.fc
    if can_id < 0 or can_id > 0x7FF:
        return Decoded("ERR_ID")
    if dlc < 0 or dlc > 8:
        return Decoded("ERR_DLC")
    fc, low = (can_id >> 7) & 0x0F, can_id & 0x7F
    node, replace = 0, False
    if fc == fc_["ESTOP"]:  # never rejected: any length, any data stops the motor
        return Decoded("OK", "ESTOP", node=low)
    if fc in (fc_["CONTROL"], fc_["CONFIG"]):
        if dlc != 8:
            return Decoded("ERR_DLC")
        kind = layout.find(fc, data[0])
        if kind is None:
            return Decoded("ERR_OPCODE")
        node = low
    elif fc == fc_["TERM"]:
        kind = layout.find(fc, low & ~layout.term_replace)
        if kind is None:
            return Decoded("ERR_ID")
        replace = bool(low & layout.term_replace)
    elif fc in (fc_["SETPOINT"], fc_["FEEDBACK"], fc_["IDENT"], fc_["STATS"], fc_["HEARTBEAT"]):
        kind = layout.find(fc, -1)
        node = low
    else:
        return Decoded("ERR_ID")
    rejected = Decoded("", node=node, replace=replace)
    if kind.dlc >= 0 and dlc != kind.dlc:
        rejected.status = "ERR_DLC"
        return rejected
    bits = int.from_bytes(data, "little")
    if bits & ~_used_bits(layout, kind):
        rejected.status = "ERR_RESERVED"
        return rejected
    fields = {}
    for f in kind.fields:
        v = _raw(f, (bits >> f.start) & ((1 << f.width) - 1))
        if f.range_checked and not f.lo <= v <= f.hi:
            rejected.status = "ERR_RANGE"
            return rejected
        fields[f.name] = v
    return Decoded("OK", kind.name, node, replace, fields)


def encode(layout, kind, fields=None, node=0, replace=False):
    """Encode raw field values (dict by name; missing fields are 0) like pa_encode: clamps to
    lo..hi and names the clamped fields. Unsigned 32-bit fields take their bit pattern."""
    try:
        k = layout.kind(kind)
    except KeyError:
        return Encoded("ERR_KIND")
    if not 0 <= node <= layout.node_max:
        return Encoded("ERR_KIND")
    fields = dict(fields or {})
    unknown = set(fields) - {f.name for f in k.fields}
    if unknown:
        raise FrameError("%s has no field(s) %s" % (k.name, ", ".join(sorted(unknown))))
    if layout.is_term(k):
        can_id = (k.fc << 7) | k.op | (layout.term_replace if replace else 0)
    else:
        can_id = (k.fc << 7) | node
    bits = k.op if layout.has_opcode(k) else 0
    clamped = []
    for f in k.fields:
        v = int(fields.get(f.name, 0))
        if f.range_checked:
            if v < f.lo or v > f.hi:
                clamped.append(f.name)
                v = min(max(v, f.lo), f.hi)
        bits |= (v & ((1 << f.width) - 1)) << f.start
    return Encoded("SATURATED" if clamped else "OK", can_id, max(k.dlc, 0),
                   bits.to_bytes(8, "little"), clamped)


def physical(layout, kind, fields):
    """Physical values (raw x scale, in each field's unit) of raw fields by name."""
    k = layout.kind(kind)
    return {name: raw * k.field(name).scale for name, raw in fields.items()}


def to_int32(v):
    """The int32 bit pattern of a raw value, as pa_msg.f and plan_item_t.field hold it."""
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


def item_fields(layout, kind, fields):
    """plan_item_t.field (PA_MAX_FIELDS int32s in PA_FIELDS_* order) from raw fields by name."""
    k = layout.kind(kind)
    out = [0] * layout.max_fields
    for name, v in fields.items():
        out[k.field(name).index] = to_int32(v)
    return out


def dbc_frame_id(layout, can_id):
    """The identifier of the docs/pinarray.dbc message for a frame: node-addressed kinds are in
    the DBC for node 0 only, so mask the node bits away; term identifiers are kept as they are."""
    if (can_id >> 7) & 0x0F == layout.fc["TERM"]:
        return can_id
    return can_id & 0x780
