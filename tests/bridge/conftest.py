"""Fixtures of the bridge tests: two real Zenoh sessions connected over tcp/127.0.0.1, multicast scouting off."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import loopback_endpoint, wait_until


@pytest.fixture(scope="session")
def quick_open_config(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A Zenoh JSON5 file that lets ``open`` return without waiting for scouted peers.

    A peer's open otherwise waits up to the scouting delay (0.5 s here, every other test) for gossip that a test
    on loopback with configured endpoints does not need; the tests wait for the connection themselves.
    """
    path = Path(tmp_path_factory.mktemp("zenoh")) / "quick_open.json5"
    path.write_text("{ open: { return_conditions: { connect_scouted: false } } }\n")
    return str(path)


@pytest.fixture
def sessions(quick_open_config: str) -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """(publisher side, subscriber side): a listening peer and a peer connected to it."""
    endpoint = loopback_endpoint()
    common = {"multicast_scouting": False, "zenoh_config_file": quick_open_config}
    first = open_session(SessionConfig(listen=(endpoint,), **common))  # type: ignore[arg-type]
    try:
        second = open_session(SessionConfig(connect=(endpoint,), listen=(), **common))  # type: ignore[arg-type]
        with second:
            assert wait_until(lambda: first.info.peers_zid() != [], 5.0), "the two sessions did not connect"
            yield first, second
    finally:
        first.close()
