"""The frame layout of firmware/include/pinarray/protocol.h, loaded from the generated layout.json."""
import json  # json.load
from dataclasses import dataclass, field  # dataclass
from pathlib import Path  # Path

LAYOUT_JSON = Path(__file__).with_name("layout.json")


@dataclass(frozen=True)
class Field:
    name: str
    index: int  # position in pa_msg.f / plan_item_t.field
    start: int  # first bit; bit b is bit b % 8 of byte b // 8
    width: int
    signed: bool
    lo: int
    hi: int
    range_checked: bool  # False: unsigned 32-bit bit pattern, never clamped or rejected
    scale: float  # physical = raw * scale
    unit: str
    doc: str
    dbc_signal: str


@dataclass(frozen=True)
class Kind:
    name: str
    kind: int  # enum pa_kind
    fc: int  # identifier bits [10:7]
    op: int  # CONTROL/CONFIG opcode (byte 0) or term form; -1: none
    dlc: int  # -1: any
    doc: str
    dbc_message: str
    fields: tuple = field(default=())

    def field(self, name):
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError("%s has no field %r (fields: %s)" % (self.name, name,
                                                            ", ".join(f.name for f in self.fields)))


class Layout:
    """Kinds, fields and constants as gen_protocol wrote them from the header."""

    def __init__(self, data):
        self.data = data
        self.protocol_version = data["protocol_version"]
        self.layout_hash = data["layout_hash"]
        self.hu_per_stroke = data["hu_per_stroke"]
        self.max_fields = data["max_fields"]
        self.node_max = data["node_max"]
        self.term_replace = data["term_replace"]
        self.fc = dict(data["function_codes"])
        self.status = dict(data["status"])
        self.status_name = {v: k for k, v in self.status.items()}
        self.flags = dict(data["flags"])
        self.kinds = tuple(
            Kind(name=k["name"], kind=k["kind"], fc=k["fc"], op=k["op"], dlc=k["dlc"], doc=k["doc"],
                 dbc_message=k["dbc_message"],
                 fields=tuple(Field(**{a: f[a] for a in Field.__dataclass_fields__})
                              for f in k["fields"]))
            for k in data["kinds"])
        self.by_name = {k.name: k for k in self.kinds}
        self.by_value = {k.kind: k for k in self.kinds}
        self._by_code = {(k.fc, k.op): k for k in self.kinds}

    def kind(self, name_or_value):
        """A kind by name ("T_RBF") or enum value."""
        table = self.by_name if isinstance(name_or_value, str) else self.by_value
        try:
            return table[name_or_value]
        except KeyError:
            raise KeyError("no frame kind %r in this layout" % (name_or_value,)) from None

    def find(self, fc, op):
        """The kind with this function code and opcode/form (op -1: kinds without one), or None."""
        return self._by_code.get((fc, op))

    def is_term(self, kind):
        return kind.fc == self.fc["TERM"]

    def has_opcode(self, kind):
        return kind.fc in (self.fc["CONTROL"], self.fc["CONFIG"])


def load(path=LAYOUT_JSON):
    with open(path) as f:
        return Layout(json.load(f))
