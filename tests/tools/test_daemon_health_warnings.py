"""The daemon warns, once per rise, when the estimator flags an unmodelled gyro bias or resets its attitude."""

from __future__ import annotations

import dataclasses
import io
import logging

import pytest

from alphanav.bridge.testing import distinct_nav_state
from alphanav.drivers.can.config import BusConfig, CanConfig
from alphanav.estimator.health import Health
from alphanav.tools.daemon import logs
from alphanav.tools.daemon.config import DaemonConfig, PipelineConfig, builtin
from alphanav.tools.daemon.daemon import Daemon
from alphanav.tools.daemon.sdnotify import Notifier
from tests.integration.daemon_process import parse_line


def test_warnings_follow_the_rising_health_bits(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = DaemonConfig(
        can=(CanConfig(source="can", bus=BusConfig(interface="virtual", channel="warn-test")),),
        pipeline=PipelineConfig(publish=False),
    )
    daemon = Daemon(builtin(cfg), notifier=Notifier({}), out_path=None)
    daemon.pipeline.estimator.unmodelled_gyro_bias_b = (4.8e-3, 0.0, 0.0)
    base = distinct_nav_state(0)
    bits = Health.GYRO_BIAS_UNMODELLED.value
    stream = io.StringIO()
    monkeypatch.delenv("JOURNAL_STREAM", raising=False)
    handler = logs.setup("notice", stream=stream)
    try:
        for health in (0, bits, bits, 0, bits | Health.ATTITUDE_RESET.value):
            daemon._emit(dataclasses.replace(base, health=health), 0.0)
    finally:
        logging.getLogger().removeHandler(handler)
    events = [parse_line(line) for line in stream.getvalue().splitlines()]
    warned = [(e["event"], e.get("bias_dph")) for e in events if e["level"] == "warning"]
    assert warned == [("gyro_bias_unmodelled", "990"), ("gyro_bias_unmodelled", "990"), ("attitude_reset", None)]


def test_a_kernel_fallback_warns_unless_the_configuration_chose_it() -> None:
    """No estimator_kernel_fallback warning for kernel = numpy nor for the 21-state model (which the kernel does
    not implement); one for a kernel that failed to load."""
    from alphanav.estimator.config import EstimatorConfig
    from alphanav.estimator.kernel import KernelStatus, unsupported
    from alphanav.tools.daemon.daemon import kernel_fell_back

    cfg18, cfg21 = EstimatorConfig(), EstimatorConfig(gyro_bias_states=True)
    assert not kernel_fell_back(KernelStatus("c"), cfg18)
    assert not kernel_fell_back(KernelStatus("numpy", "estimator.kernel = numpy"), cfg18)
    assert not kernel_fell_back(KernelStatus("numpy", unsupported(cfg21)), cfg21)
    assert kernel_fell_back(KernelStatus("numpy", "compiled kernel not available: x"), cfg18)


def test_dronecan_node_conflicts_silence_and_restarts_are_logged(monkeypatch: pytest.MonkeyPatch) -> None:
    """The decoder counts a node's events; the supervisor's tick logs each rise once, with the decoder's detail."""
    import time

    from alphanav.drivers.dronecan import DroneCanConfig
    from tests.drivers.dronecan.peer import frames_of, node_status

    cfg = DaemonConfig(
        can=(DroneCanConfig(source="gnss", bus=BusConfig(interface="virtual", channel="node-warn-test")),),
        pipeline=PipelineConfig(publish=False),
    )
    daemon = Daemon(builtin(cfg), notifier=Notifier({}), out_path=None)
    # the source as start() opens it, without the reader threads: the test feeds its decoder and ticks itself
    from alphanav.tools.daemon.daemon import _Reader

    daemon._readers.append(_Reader(0, daemon._open_source(daemon.infos[0])))
    decoder = daemon._readers[0].source.driver.decoder  # type: ignore[attr-defined]
    stream = io.StringIO()
    monkeypatch.delenv("JOURNAL_STREAM", raising=False)
    handler = logs.setup("notice", stream=stream)
    now = time.monotonic()
    decoder._clock = lambda: now  # a controlled clock for its silence checks (live: time.monotonic)
    tids: dict[int, int] = {}

    def status(uptime: int, t: float, node: int = 30) -> None:
        tid = tids[node] = tids.get(node, -1) + 1
        for f in frames_of(node_status(uptime_sec=uptime, health=0, mode=0), node_id=node, transfer_id=tid):
            decoder.feed(f, t, [])

    try:
        status(100, now - 0.2)
        status(5, now - 0.1)  # uptime went back: a restart
        daemon.tick(now)
        daemon.tick(now)  # nothing new: nothing logged
        status(2, now)  # back again within 30 s: two devices on node id 30
        daemon.tick(now)
        status(7, now - 10.0, node=31)  # node 31, last heard 10 s ago: silent (silent_after_s = 3)
        daemon.tick(now)
    finally:
        logging.getLogger().removeHandler(handler)
        daemon._readers[0].source.close()
    events = [parse_line(line) for line in stream.getvalue().splitlines()]
    nodes = [(e["level"], e["what"], e["count"]) for e in events if e["event"] == "dronecan_node"]
    assert nodes == [("notice", "restart", "1"), ("warning", "conflict", "1"), ("warning", "silent", "1")]
    conflict = next(e for e in events if e.get("what") == "conflict")
    assert conflict["source"] == "gnss" and "two devices share this node id" in conflict["detail"]
