"""Shared fixtures. A test that leaves a CAN bus, socket or Zenoh session open fails (as in python-can's own
test suite): sockets and buses are remembered as they are made and checked after every test, Zenoh sessions
through the registry of :mod:`bridge.session`."""

from __future__ import annotations

import gc
import logging
import socket
import sys
import weakref
from collections.abc import Iterator
from typing import Any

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


# Every socket and python-can bus made is remembered (weakly) as it is made: looking for them among all the
# garbage collector's objects instead cost ~0.3 s per scan in a process that has imported numpy, scipy, Zenoh and
# matplotlib (two scans and a collection per test: minutes of a run).
_made: weakref.WeakSet[Any] = weakref.WeakSet()
_socket_init = socket.socket.__init__


def _remember_socket(self: socket.socket, *args: Any, **kwargs: Any) -> None:
    _socket_init(self, *args, **kwargs)
    _made.add(self)


socket.socket.__init__ = _remember_socket  # type: ignore[method-assign]
_bus_type: list[type] = []  # python-can's BusABC, once python-can is imported (see _watch_buses)


def _watch_buses() -> None:
    """Remember every python-can bus from the moment python-can is imported (imported by the tests that use it,
    so the others pay nothing); the buses made before this call are found once among the collector's objects."""
    can = sys.modules.get("can")
    bus_type = getattr(can, "BusABC", None)
    if bus_type is None or _bus_type:
        return
    _bus_type.append(bus_type)
    bus_init = bus_type.__init__

    def remember_bus(self: Any, *args: Any, **kwargs: Any) -> None:
        bus_init(self, *args, **kwargs)
        _made.add(self)

    bus_type.__init__ = remember_bus
    for obj in gc.get_objects():
        try:
            if isinstance(obj, bus_type):
                _made.add(obj)
        except ReferenceError:  # weak proxies of collected objects
            continue


def _open_resources() -> set[int]:
    """Open sockets, and python-can buses not shut down."""
    _watch_buses()
    found = set()
    for obj in list(_made):
        if isinstance(obj, socket.socket):
            if obj.fileno() != -1:
                found.add(id(obj))
        elif not getattr(obj, "_is_shutdown", True):
            found.add(id(obj))
    return found


@pytest.fixture(autouse=True)
def no_leaked_sockets(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves a socket or a CAN bus it opened still open."""
    before = _open_resources()
    _bus_warnings.leaks.clear()
    yield
    leaked = _open_resources() - before
    if leaked:  # what only a reference cycle keeps alive is closed by its collection (a bus logs its warning then)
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


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The files that have slow tests first (a stable sort): run with ``--dist loadfile`` (tools/check.py), the
    longest files then start first instead of one of them running alone at the end while the other cores idle."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in slow_files)


def pytest_configure(config: pytest.Config) -> None:
    """Hypothesis without its wall-clock checks: the per-example deadline (200 ms by default) and the "too slow"
    health check fail a test for the machine's speed, not its code (a loaded CI machine: issue 16). Not imported
    where the plugin is off (the vcan stage in the VM, where every import costs seconds)."""
    if config.pluginmanager.has_plugin("hypothesispytest"):
        from hypothesis import HealthCheck, settings

        settings.register_profile("alphanav", deadline=None, suppress_health_check=[HealthCheck.too_slow])
        settings.load_profile("alphanav")
