"""The Python codec (pinarray_proto, from layout.json) agrees with every golden vector."""
import pytest  # pytest.raises

import pinarray_proto


def test_decodes_every_encode_vector(golden):
    for v in golden["frames"]:
        d = pinarray_proto.decode(v["id"], v["dlc"], v["data"])
        assert (d.status, d.kind, d.node, d.replace) == ("OK", v["kind"], v["node"], v["replace"]), v["name"]
        assert d.fields == v["fields"], v["name"]
        assert pinarray_proto.physical(d.kind, d.fields) == v["physical"], v["name"]


def test_encodes_every_input_like_pa_encode(golden):
    for v in golden["frames"]:
        for key in ("input", "fields"):
            e = pinarray_proto.encode(v["kind"], v[key], node=v["node"], replace=v["replace"])
            assert (e.id, e.dlc, list(e.data)) == (v["id"], v["dlc"], v["data"]), (v["name"], key)
            if key == "input":
                assert e.status == v["encode_status"], v["name"]
                assert sorted(e.clamped) == sorted(v["clamped"]), v["name"]
            else:
                assert (e.status, e.clamped) == ("OK", []), v["name"]


def test_decode_statuses_like_pa_decode(golden):
    seen = set()
    for v in golden["decode"]:
        d = pinarray_proto.decode(v["id"], v["dlc"], v["data"])
        seen.add(d.status)
        assert (d.status, d.kind, d.node, d.replace) == (v["status"], v["kind"], v["node"], v["replace"]), v["name"]
        assert d.fields == v["fields"], v["name"]
    assert seen >= {"OK", "ERR_ID", "ERR_DLC", "ERR_OPCODE", "ERR_RESERVED", "ERR_RANGE"}


def test_bad_calls_are_clear_errors():
    assert pinarray_proto.encode("NO_SUCH_KIND").status == "ERR_KIND"
    assert pinarray_proto.encode("SETPOINT", {"VALUE": 1}, node=128).status == "ERR_KIND"
    with pytest.raises(pinarray_proto.FrameError, match="no field"):
        pinarray_proto.encode("T_RBF", {"SIGMA": 3})
    with pytest.raises(pinarray_proto.FrameError, match="at most 8"):
        pinarray_proto.decode(0x101, 8, bytes(9))


def test_plan_item_fields_are_int32_bit_patterns():
    f = pinarray_proto.item_fields("CFG_ASSIGN", {"UID": 0xFFFFFFFE, "NODE": 3})
    assert f == [-2, 3, 0, 0, 0, 0, 0]
