"""The processing loop drains a backlog without losing a batch: it takes at most 256 queued batches before its
periodic work, and the batch it stops at must still be processed (a regression: the 257th was dropped, which
only showed when the loop fell that far behind, on a loaded machine; the stop, dropped so, hung the daemon)."""

from __future__ import annotations

import threading

import pytest

from alphanav.drivers.can.config import ALPHANAV_SIGNALS, BusConfig, CanConfig
from alphanav.tools.daemon import daemon as daemon_mod
from alphanav.tools.daemon.config import DaemonConfig, PipelineConfig, builtin
from alphanav.tools.daemon.daemon import Daemon
from alphanav.tools.daemon.demo import demo_errors, estimator_config
from alphanav.tools.daemon.sdnotify import Notifier
from alphanav.tools.sim import simulate


@pytest.mark.parametrize("batches", [1, 255, 256, 257, 513, 1000])
def test_every_queued_batch_reaches_the_pipeline(batches: int) -> None:
    can = CanConfig(source="can", signals=ALPHANAV_SIGNALS, bus=BusConfig(interface="virtual", channel="backlog"))
    cfg = DaemonConfig(can=(can,), estimator=estimator_config(demo_errors(), aligned=False),
                       pipeline=PipelineConfig(publish=False))  # fmt: skip
    daemon = Daemon(builtin(cfg), notifier=Notifier({}))
    daemon._readers.append(daemon_mod._Reader(0, source=None))  # type: ignore[arg-type]  # no thread: queued here
    samples = simulate("car-figure8", duration_s=batches / 1000.0 + 0.01, seed=1, errors=demo_errors()).samples()
    per_batch = len(samples) // batches
    queued = [samples[i * per_batch : (i + 1) * per_batch] for i in range(batches)]
    for batch in queued:
        daemon._queue.put((0, batch, 0))
    daemon._queue.put(daemon_mod._STOP)
    loop = threading.Thread(target=daemon._process, daemon=True)  # the processing loop: it returns at the stop
    loop.start()
    loop.join(120.0)  # a hang guard only: the loop has nothing to wait for
    assert not loop.is_alive(), "the stop was lost: it was taken from the queue and dropped"
    assert daemon._readers[0].dequeued == sum(len(b) for b in queued)
    assert sum(daemon.pipeline.samples[0]) == batches * per_batch
