"""The health bit ``input_dropped``: states computed after input was lost unseen (the kernel dropped frames,
``kernel_overflow``; the daemon's queue dropped samples) carry it for ``pipeline.input_dropped_hold_s``.

Controlled: the pipeline is given its host times; the daemon's processing loop is given its queue's items (as
tests/tools/test_daemon_backlog.py does); the daemon with its threads reads a real CanSource whose kernel
socket (a UDP socket on loopback, as in tests/drivers/test_can_socket_stats.py) drops datagrams, and the order
of what it saw comes from its one FIFO queue, not from timing. The vcan0 run is tools/bench/vcan_rate.py.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from alphanav.drivers.can.config import ALPHANAV_SIGNALS, BusConfig, CanConfig
from alphanav.drivers.can.source import CanSource
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.health import Health
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import AngularAcceleration, AngularRate, SpecificForce
from alphanav.estimator.state import Mode, NavState
from alphanav.tools.daemon import daemon as daemon_mod
from alphanav.tools.daemon.config import DaemonConfig, PipelineConfig, SourceInfo, builtin
from alphanav.tools.daemon.daemon import Daemon
from alphanav.tools.daemon.demo import demo_errors, estimator_config
from alphanav.tools.daemon.pipeline import Pipeline
from alphanav.tools.daemon.sdnotify import Notifier
from alphanav.tools.daemon.sources import Source
from alphanav.tools.sim import simulate
from tests.drivers.test_can_socket_stats import _BusWithSocket, _flood
from tests.integration.make_daemon_vcan_log import LOG, STRETCH

_DROPPED = Health.INPUT_DROPPED


def _imu(pipe: Pipeline, k0: int, k1: int) -> None:
    z, g = (0.0, 0.0, 0.0), (0.0, 0.0, -9.8)
    for k in range(k0, k1):
        t = k * 1e-3
        host = 100.0 + t
        batch = [AngularAcceleration(t, z, time_receive=host), SpecificForce(t, g, time_receive=host)]
        pipe.feed(0, [*batch, AngularRate(t, z, time_receive=host)], host)


def test_the_pipeline_flags_the_states_within_the_hold_after_a_loss() -> None:
    states: list[NavState] = []
    est = Estimator(EstimatorConfig(mode=Mode.AAINS, use_gps=False))
    pipe = Pipeline(
        est, ["imu"], [0], lambda s, t: states.append(s), window_s=0.002, max_hold_s=0.05, source_timeout_s=0.5,
        input_dropped_hold_s=0.3,
    )  # fmt: skip
    _imu(pipe, 0, 1500)
    assert states and not any(s.health & _DROPPED for s in states)
    pipe.note_input_dropped(0, 100.0 + 1.4995)  # between the samples of 1.499 s and 1.500 s
    _imu(pipe, 1500, 2500)
    flagged = [s.time for s in states if s.health & _DROPPED]
    # from the first state after the loss to the last within 0.3 s of host time (receive = 100 s + sample time)
    assert min(flagged) == pytest.approx(1.500) and max(flagged) == pytest.approx(1.799)
    assert len(flagged) == 300
    assert pipe.counters()["imu"]["input_dropped"] == 1


@pytest.fixture
def daemon_config() -> Iterator[DaemonConfig]:
    can_cfg = CanConfig(source="can", signals=ALPHANAV_SIGNALS, bus=BusConfig(interface="virtual", channel="lost"))
    # a hold far longer than the test, so that no state's flag depends on how fast this machine is
    yield DaemonConfig(can=(can_cfg,), estimator=estimator_config(demo_errors(), aligned=False),
                       pipeline=PipelineConfig(publish=False, input_dropped_hold_s=600.0))  # fmt: skip


def test_the_processing_loop_flags_the_states_after_the_loss_it_is_told_of(daemon_config: DaemonConfig) -> None:
    daemon = Daemon(builtin(daemon_config), notifier=Notifier({}))
    daemon._readers.append(daemon_mod._Reader(0, source=None))  # type: ignore[arg-type]  # no thread: queued here
    samples = simulate("car-figure8", duration_s=3.0, seed=1, errors=demo_errors()).samples()
    half = len(samples) // 2
    split = samples[half].time
    daemon._queue.put((0, samples[:half], 0))
    daemon._queue.put((0, [], 7))  # a loss with no samples (the kernel dropped all a poll had)
    daemon._queue.put((0, samples[half:], 7))
    daemon._queue.put(daemon_mod._STOP)
    emitted: list[NavState] = []
    daemon.pipeline._emit = lambda s, t: emitted.append(s)
    loop = threading.Thread(target=daemon._process, daemon=True)
    loop.start()
    loop.join(120.0)  # a hang guard only
    assert not loop.is_alive()
    before = [s for s in emitted if s.time < split]
    after = [s for s in emitted if s.time > split]
    assert before and after and not any(s.health & _DROPPED for s in before)
    assert all(s.health & _DROPPED for s in after)
    assert daemon.pipeline.input_dropped == [1]  # one loss, noted once (the count did not change after it)


def test_kernel_drops_of_a_live_source_flag_the_states_and_its_status(
    daemon_config: DaemonConfig, tmp_path: Path
) -> None:
    frames = list(can.LogReader(str(LOG)))
    # the split between two epochs (an epoch's frames share a time stamp), after the estimator's levelling second
    cut = next(i for i in range(len(frames) // 2, len(frames)) if frames[i].timestamp != frames[i - 1].timestamp)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    can_cfg = daemon_config.can[0]
    assert isinstance(can_cfg, CanConfig)
    cfg = DaemonConfig(
        can=(CanConfig(source="can", signals=can_cfg.signals, bus=BusConfig(interface="virtual", channel="lost",
                                                                             receive_buffer_bytes=1)),),
        estimator=daemon_config.estimator,
        pipeline=daemon_config.pipeline,
    )  # fmt: skip

    def open_source(info: SourceInfo) -> Source:
        assert isinstance(info.config, CanConfig)
        return Source(info, CanSource(info.config, bus_factory=lambda _c, _f: _BusWithSocket(rx)))

    out = tmp_path / "states.jsonl"
    daemon = Daemon(builtin(cfg), notifier=Notifier({}), out_path=out, open_source=open_source)
    sender = can.Bus(interface="virtual", channel="socket-stats", ignore_config=True)  # _BusWithSocket's channel
    try:
        daemon.start()
        for msg in frames[:cut]:
            sender.send(msg)
        _until(lambda: sum(daemon.frames_read().values()) == cut)  # the reader has these before the loss
        _flood(rx, tx)  # the "kernel" drops datagrams: counted at the reader's next poll
        for msg in frames[cut:]:
            sender.send(msg)
        _until(lambda: sum(daemon.frames_read().values()) == len(frames))
        daemon.tick(time.monotonic())
        status = daemon.status()
    finally:
        daemon.stop("end")
        sender.shutdown()
        rx.close()
        tx.close()
    assert status.counters["can"]["kernel_dropped"] > 0
    assert "kernel_overflow" in status.source_states["can"]
    states = [json.loads(line) for line in out.read_text().splitlines()]
    # the sensor's time starts near the log's first stamp and runs STRETCH times slower than the stamps
    split = (frames[cut].timestamp - frames[0].timestamp) / STRETCH
    before = [s for s in states if s["time"] < split - 0.05]
    after = [s for s in states if s["time"] > split + 0.05]
    assert before and after
    assert not any(s["health"] & _DROPPED for s in before)
    assert all(s["health"] & _DROPPED for s in after)


def _until(done: object, guard_s: float = 60.0) -> None:
    """Wait for ``done()`` (a hang guard, not a timing assumption: the test's order comes from the queue)."""
    deadline = time.monotonic() + guard_s
    while not done():  # type: ignore[operator]
        assert time.monotonic() < deadline, "the daemon did not read the frames sent"
        time.sleep(0.01)
