"""pa_layout_hash() of firmware/src/protocol.c, recomputed from the layout JSON."""
import re  # re.search
from pathlib import Path  # Path

FNV_OFFSET = 2166136261
FNV_PRIME = 16777619


def _bytes(h, b):
    for c in b:
        h = ((h ^ c) * FNV_PRIME) & 0xFFFFFFFF
    return h


def _str(h, s):
    return _bytes(h, s.encode() + b"\0")  # with its terminator, as pa_fnv_str


def _u32(h, v):
    return _bytes(h, (v & 0xFFFFFFFF).to_bytes(4, "little"))


def layout_hash(layout):
    """FNV-1a 32 over every kind (name, fc, op, dlc), then every field (KIND.NAME, start, width,
    signed, lo, hi, round(scale * 2^40) as 64 bits, unit), in header order: the sequence
    pa_layout_hash() hashes."""
    h = FNV_OFFSET
    for k in layout.kinds:
        h = _str(h, k.name)
        for v in (k.fc, k.op, k.dlc):
            h = _u32(h, v)
    for k in layout.kinds:
        for f in k.fields:
            h = _str(h, "%s.%s" % (k.name, f.name))
            for v in (f.start, f.width, int(f.signed), f.lo, f.hi):
                h = _u32(h, v)
            q = int(f.scale * 2.0 ** 40 + 0.5)  # the same double arithmetic as pa_fnv_scale()
            h = _u32(h, q & 0xFFFFFFFF)
            h = _u32(h, q >> 32)
            h = _str(h, f.unit)
    return h


def header_constants(header_path):
    """(PA_PROTOCOL_VERSION, PA_LAYOUT_HASH) as #defined in a protocol.h."""
    text = Path(header_path).read_text()
    version = re.search(r"#define\s+PA_PROTOCOL_VERSION\s+(\d+)", text)
    hash_ = re.search(r"#define\s+PA_LAYOUT_HASH\s+(0x[0-9a-fA-F]+)u?", text)
    if not version or not hash_:
        raise ValueError("%s does not define PA_PROTOCOL_VERSION and PA_LAYOUT_HASH" % header_path)
    return int(version.group(1)), int(hash_.group(1), 16)


def firmware_matches(layout, heartbeat_fields):
    """Whether a module's decoded HEARTBEAT says it was built from this layout."""
    return (heartbeat_fields.get("VERSION") == layout.protocol_version
            and heartbeat_fields.get("LAYOUT_HASH") == layout.layout_hash)
