"""Shared fixtures. A test that leaves a CAN bus, socket or Zenoh session open fails (as in python-can's own
test suite): sockets are checked with the garbage collector's view of live objects after every test, Zenoh
sessions through the registry of :mod:`bridge.session`."""

from __future__ import annotations

import gc
import logging
import socket
import sys
from collections.abc import Iterator

import pytest


class _BusNotShutDown(logging.Handler):
    """Records python-can's warning for a bus collected without ``shutdown()`` (BusABC.__del__ logs it)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.leaks: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if "was not properly shut down" in record.getMessage():
            self.leaks.append(record.getMessage())


_bus_warnings = _BusNotShutDown()
logging.getLogger("can").addHandler(_bus_warnings)


def _open_resources() -> set[int]:
    """Open sockets, and python-can buses not shut down (only looked for once python-can is imported)."""
    can = sys.modules.get("can")
    bus_type = getattr(can, "BusABC", None)
    found = set()
    for obj in gc.get_objects():
        try:
            if isinstance(obj, socket.socket):
                if obj.fileno() != -1:
                    found.add(id(obj))
            elif bus_type is not None and isinstance(obj, bus_type) and not getattr(obj, "_is_shutdown", True):
                found.add(id(obj))
        except ReferenceError:  # weak proxies of collected objects
            continue
    return found


@pytest.fixture(autouse=True)
def no_leaked_sockets(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves a socket or a CAN bus it opened still open."""
    before = _open_resources()
    _bus_warnings.leaks.clear()
    yield
    gc.collect()
    leaked = _open_resources() - before
    if leaked:
        pytest.fail(f"{request.node.nodeid} left {len(leaked)} socket(s) or CAN bus(es) open", pytrace=False)
    if _bus_warnings.leaks:
        pytest.fail(f"{request.node.nodeid}: {'; '.join(_bus_warnings.leaks)}", pytrace=False)


@pytest.fixture(autouse=True)
def no_leaked_zenoh_sessions(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves a Zenoh session it opened through ``bridge.session`` open (and close it).

    Only looked at once ``bridge.session`` is imported, so other tests pay nothing; sessions of wider-scoped
    fixtures, open before the test started, are not the test's.
    """
    module = sys.modules.get("alphanav.bridge.session")
    before = {id(s) for s in module.open_sessions()} if module is not None else set()
    yield
    module = sys.modules.get("alphanav.bridge.session")
    if module is None:
        return
    leaked = [s for s in module.open_sessions() if id(s) not in before]
    for session in leaked:
        session.close()
    if leaked:
        pytest.fail(f"{request.node.nodeid} left {len(leaked)} Zenoh session(s) open", pytrace=False)
