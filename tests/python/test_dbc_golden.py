"""Every golden frame decodes with cantools + docs/pinarray.dbc to the C decoder's fields."""
import os  # os.environ

import cantools  # cantools.database.load_file
import pytest  # pytest.raises, pytest.skip

import pinarray_proto  # dbc_frame_id
from conftest import accepted


def dbc_message(dbc, layout, v):
    msg = dbc.get_message_by_frame_id(pinarray_proto.dbc_frame_id(v["id"]))
    kind = layout.kind(v["kind"])
    want = kind.dbc_message + ("_REPLACE" if v["replace"] else "")
    assert msg.name == want, v["name"]
    return msg, kind


def test_every_accepted_golden_frame_decodes_to_the_same_fields(dbc, layout, golden):
    frames = accepted(golden)
    assert len(frames) > 200
    for v in frames:
        msg, kind = dbc_message(dbc, layout, v)
        data = bytes(v["data"][:v["dlc"]])
        phys = msg.decode(data, decode_choices=False, scaling=True)
        raw = msg.decode(data, decode_choices=False, scaling=False)
        want = {f.dbc_signal: v["fields"][f.name] for f in kind.fields}
        if layout.has_opcode(kind):
            want["OPCODE"] = kind.op
        assert raw == want, v["name"]  # same signals, nothing missing, nothing extra
        for f in kind.fields:
            # cantools computes raw * factor + offset: exactly the C decoder's raw * scale.
            assert phys[f.dbc_signal] == v["fields"][f.name] * f.scale, (v["name"], f.name)
            assert phys[f.dbc_signal] == v["physical"][f.name], (v["name"], f.name)


def test_cantools_encodes_the_golden_bytes(dbc, layout, golden):
    for v in golden["frames"]:
        msg, kind = dbc_message(dbc, layout, v)
        signals = {f.dbc_signal: v["physical"][f.name] for f in kind.fields}
        if layout.has_opcode(kind):
            signals["OPCODE"] = kind.op
        data = msg.encode(signals, scaling=True, strict=True)
        assert msg.length == v["dlc"], v["name"]
        assert data == bytes(v["data"][:v["dlc"]]), v["name"]


def test_every_term_identifier_and_node0_id_is_in_the_dbc(dbc, layout):
    ids = {m.frame_id for m in dbc.messages}
    want = set()
    for k in layout.kinds:
        if layout.is_term(k):
            want |= {(k.fc << 7) | k.op, (k.fc << 7) | k.op | layout.term_replace}
        else:
            want.add(k.fc << 7)
    assert ids == want


def test_other_nodes_decode_through_the_masked_id(dbc, layout):
    enc = pinarray_proto.encode("FEEDBACK", {"POSITION": 32768, "SEQ": 9}, node=77)
    with pytest.raises(KeyError):
        dbc.get_message_by_frame_id(enc.id)  # the DBC has node 0 only ...
    msg = dbc.get_message_by_frame_id(pinarray_proto.dbc_frame_id(enc.id))  # ... so mask
    assert msg.decode(enc.data)["POSITION"] == 0.5
    assert msg.decode(enc.data)["SEQ"] == 9


def test_all_nodes_dbc_decodes_every_frame_by_its_exact_id(dbc, layout, golden):
    path = os.environ.get("PINARRAY_DBC_ALL_NODES")
    if not path:
        pytest.skip("PINARRAY_DBC_ALL_NODES not set (ctest sets it to the build's copy)")
    full = cantools.database.load_file(path)
    for v in accepted(golden):
        msg = full.get_message_by_frame_id(v["id"])  # no masking: one message per node
        base = dbc.get_message_by_frame_id(pinarray_proto.dbc_frame_id(v["id"]))
        node = v["id"] & 0x7F
        assert msg.name == (base.name if msg.frame_id == base.frame_id else "%s_N%d" % (base.name, node))
        data = bytes(v["data"][:v["dlc"]])
        assert msg.decode(data, decode_choices=False) == base.decode(data, decode_choices=False), v["name"]
