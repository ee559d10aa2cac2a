"""Starts one tal-server for the whole session (TAL_SERVER_BIN, else the repository's release
build) and hands its address to the tests.
"""

import os
import pathlib

import pytest

from tal_gym.connection import LocalServer

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session", autouse=True)
def server_bin():
    binary = os.environ.setdefault("TAL_SERVER_BIN", str(REPO / "target" / "release" / "tal-server"))
    if not os.access(binary, os.X_OK):
        pytest.fail(f"no tal-server at {binary}: run `cargo build --release -p tal-server` or set TAL_SERVER_BIN")
    return binary


@pytest.fixture(scope="session")
def server(server_bin):
    local = LocalServer()
    yield local.address
    local.stop()
