"""layout.json hashes to the header's PA_LAYOUT_HASH, so Python detects a firmware from another header."""
import copy  # copy.deepcopy

from pinarray_proto import layout as layout_mod
from pinarray_proto import hashing as lh


def test_layout_json_hashes_to_the_header_constant(layout, header):
    version, const = lh.header_constants(header)
    assert layout.protocol_version == version
    assert layout.layout_hash == const
    assert lh.layout_hash(layout) == const, "layout.json and protocol.h differ: run regen-protocol"


def test_golden_vectors_are_from_this_layout(layout, golden):
    assert golden["layout_hash"] == layout.layout_hash
    assert golden["protocol_version"] == layout.protocol_version


def test_any_layout_change_changes_the_hash(layout):
    base = lh.layout_hash(layout)
    changes = [("kinds", 0, "dlc", 8), ("kinds", 20, "op", 9), ("fields", 15, 2, "width", 15),
               ("fields", 15, 0, "lo", -32767), ("fields", 12, 1, "name", "Q"),
               ("fields", 18, 0, "signed", True)]
    for change in changes:
        data = copy.deepcopy(layout.data)
        if change[0] == "kinds":
            data["kinds"][change[1]][change[2]] = change[3]
        else:
            data["kinds"][change[1]]["fields"][change[2]][change[3]] = change[4]
        assert lh.layout_hash(layout_mod.Layout(data)) != base, change


def test_heartbeat_of_this_build_matches(layout, golden):
    hb = [v for v in golden["frames"] if v["name"] == "HEARTBEAT/this_build"]
    assert len(hb) == 1
    assert lh.firmware_matches(layout, hb[0]["fields"])
    other = dict(hb[0]["fields"], LAYOUT_HASH=hb[0]["fields"]["LAYOUT_HASH"] ^ 1)
    assert not lh.firmware_matches(layout, other)
