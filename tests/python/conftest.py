"""pytest fixtures for the protocol tests: the golden vectors, the DBC and the layout.

Paths come from the environment ctest sets (PINARRAY_GOLDEN_JSON, PINARRAY_DBC,
PINARRAY_PROTOCOL_H), else from this checkout.
"""
import json  # json.load
import os  # os.environ
from pathlib import Path  # Path

import cantools  # cantools.database.load_file
import pytest  # pytest.fixture

REPO = Path(__file__).resolve().parents[2]


def path(var, default):
    return Path(os.environ.get(var, REPO / default))


@pytest.fixture(scope="session")
def golden():
    with open(path("PINARRAY_GOLDEN_JSON", "tests/golden/vectors.json")) as f:
        return json.load(f)


@pytest.fixture(scope="session")
def dbc():
    return cantools.database.load_file(str(path("PINARRAY_DBC", "docs/pinarray.dbc")))


@pytest.fixture(scope="session")
def header():
    return path("PINARRAY_PROTOCOL_H", "firmware/include/pinarray/protocol.h")


@pytest.fixture(scope="session")
def layout():
    import pinarray_proto
    return pinarray_proto.LAYOUT


def accepted(golden):
    """Every golden frame the C decoder accepted: the encode vectors and the OK decode vectors."""
    return golden["frames"] + [v for v in golden["decode"] if v["status"] == "OK"]
