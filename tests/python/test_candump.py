"""python -m pinarray_proto.candump decodes candump output, with its codec and with the DBC."""
import io  # io.StringIO
import os  # os.environ
from pathlib import Path  # Path

from pinarray_proto import candump
from conftest import REPO


def candump_lines(vectors):
    """The golden frames as `candump vcan0` prints them."""
    return "".join("  vcan0  %03X   [%d]  %s\n" % (v["id"], v["dlc"],
                                                 " ".join("%02X" % b for b in v["data"][:v["dlc"]]))
                   for v in vectors)


def run(args, text, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    assert candump.main(args) == 0
    return capsys.readouterr().out.splitlines()


def test_codec_view_names_kinds_nodes_and_rejections(golden, capsys, monkeypatch):
    frames = golden["frames"]
    out = run([], candump_lines(frames), capsys, monkeypatch)
    assert len(out) == len(frames)
    for line, v in zip(out, frames):
        assert line.split()[1] == v["kind"], line
        if not v["kind"].startswith("T_"):
            assert "node=%d" % v["node"] in line, line
    bad = [v for v in golden["decode"] if v["status"] == "ERR_RESERVED"][:5]
    out = run([], candump_lines(bad), capsys, monkeypatch)
    assert all(line.endswith("REJECTED ERR_RESERVED") for line in out), out


def test_dbc_view_masks_node_ids(golden, capsys, monkeypatch):
    dbc = os.environ.get("PINARRAY_DBC", str(Path(REPO, "docs/pinarray.dbc")))
    fb = [v for v in golden["frames"] if v["kind"] == "FEEDBACK" and v["node"] != 0]
    assert fb
    out = run(["--dbc", dbc], candump_lines(fb), capsys, monkeypatch)
    for line, v in zip(out, fb):
        assert line.split()[1:3] == ["FEEDBACK", "node=%d" % v["node"]], line
