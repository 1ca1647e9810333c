"""A single source's reader runs the pipeline itself (``Daemon._read_and_process``): the same states as the
queued path for the same polls, a loss flagged between the polls around it, a driver bug counted and survived,
a pipeline failure reported. Controlled: a scripted driver hands out the polls (no bus, no thread, no timing),
and the loop ends when the script does."""

from __future__ import annotations

import json
from pathlib import Path

from alphanav.drivers.can.config import ALPHANAV_SIGNALS, BusConfig, CanConfig
from alphanav.estimator.health import Health
from alphanav.estimator.samples import Sample
from alphanav.tools.daemon import daemon as daemon_mod
from alphanav.tools.daemon.config import DaemonConfig, PipelineConfig, builtin
from alphanav.tools.daemon.daemon import Daemon
from alphanav.tools.daemon.demo import demo_errors, estimator_config
from alphanav.tools.daemon.output import StatesFile
from alphanav.tools.daemon.sdnotify import Notifier
from alphanav.tools.daemon.sources import Source
from alphanav.tools.sim import simulate

#: a poll that raises (a driver bug) instead of returning samples
RAISE = "raise"


class _Script:
    """A driver whose polls are given: batches of samples, RAISE, or an int (its kernel drops from then on).
    At the script's end it stops the daemon, so the loop returns."""

    def __init__(self, daemon: Daemon, polls: list[list[Sample] | str | int]) -> None:
        self._daemon, self._polls = daemon, list(polls)
        self.kernel_dropped = 0

    def poll(self, timeout: float) -> list[Sample]:
        while self._polls:
            item = self._polls.pop(0)
            if item == RAISE:
                raise RuntimeError("a driver bug")
            if isinstance(item, int):
                self.kernel_dropped = item
                continue
            assert isinstance(item, list)
            return item
        self._daemon._stopping.set()
        return []


def _daemon(out: Path) -> Daemon:
    can = CanConfig(source="can", signals=ALPHANAV_SIGNALS, bus=BusConfig(interface="virtual", channel="inline"))
    # a hold far longer than the test: no flag depends on how fast this machine is
    cfg = DaemonConfig(can=(can,), estimator=estimator_config(demo_errors(), aligned=False),
                       pipeline=PipelineConfig(publish=False, input_dropped_hold_s=600.0))  # fmt: skip
    daemon = Daemon(builtin(cfg), notifier=Notifier({}))
    daemon.out = StatesFile(out)
    return daemon


def _batches(n: int) -> list[list[Sample]]:
    samples = simulate("car-figure8", duration_s=2.0, seed=3, errors=demo_errors()).samples()
    size = len(samples) // n
    return [samples[i * size : (i + 1) * size] for i in range(n)]


def _inline(daemon: Daemon, polls: list[list[Sample] | str | int]) -> daemon_mod._Reader:
    r = daemon_mod._Reader(0, Source(daemon.infos[0], _Script(daemon, polls)))  # type: ignore[arg-type]
    daemon._readers.append(r)
    daemon._read_and_process(r)  # on this thread: it returns at the script's end
    daemon._finish_inline()
    return r


def test_a_single_source_runs_inline() -> None:
    daemon = _daemon(Path("/dev/null"))
    assert daemon.inline and len(daemon.infos) == 1


def test_inline_gives_the_queued_paths_states(tmp_path: Path) -> None:
    batches = _batches(40)
    queued = _daemon(tmp_path / "queued.jsonl")
    queued._readers.append(daemon_mod._Reader(0, source=None))  # type: ignore[arg-type]  # no thread: queued here
    for i, batch in enumerate(batches):
        queued._queue.put((0, batch, 0 if i < 20 else 5))  # 5 samples lost before the 21st batch
    queued._queue.put(daemon_mod._STOP)
    queued._process()
    inline = _daemon(tmp_path / "inline.jsonl")
    r = _inline(inline, [*batches[:20], 5, *batches[20:]])
    assert queued.out is not None and inline.out is not None
    queued.out.close()
    inline.out.close()
    a, b = (tmp_path / "queued.jsonl").read_bytes(), (tmp_path / "inline.jsonl").read_bytes()
    assert a.count(b"\n") > 900 and a == b
    assert r.dequeued == r.enqueued == sum(len(x) for x in batches) and r.depth == 0
    assert inline.pipeline.input_dropped == [1] and r.lost_seen == 5


def test_the_states_after_a_loss_are_flagged_and_a_driver_bug_is_survived(tmp_path: Path) -> None:
    batches = _batches(10)
    daemon = _daemon(tmp_path / "states.jsonl")
    r = _inline(daemon, [*batches[:7], RAISE, 3, *batches[7:]])
    assert r.errors == 1 and daemon.processing_error is None
    assert sum(daemon.pipeline.samples[0]) == sum(len(b) for b in batches)
    assert daemon.out is not None
    daemon.out.close()
    states = [json.loads(line) for line in (tmp_path / "states.jsonl").read_text().splitlines()]
    flags = [bool(s["health"] & Health.INPUT_DROPPED.value) for s in states]
    split = batches[7][0].time  # the first sample after the loss
    assert flags == [s["time"] >= split for s in states] and any(flags) and not all(flags)
    assert daemon.pipeline.input_dropped == [1]


def test_a_pipeline_failure_is_reported(tmp_path: Path) -> None:
    daemon = _daemon(tmp_path / "states.jsonl")

    def fail(*_: object) -> None:
        raise ValueError("the estimator broke")

    daemon.pipeline.feed = fail  # type: ignore[method-assign]
    r = daemon_mod._Reader(0, Source(daemon.infos[0], _Script(daemon, _batches(2))))  # type: ignore[arg-type]
    daemon._read_and_process(r)  # returns at the failure: nothing stops it otherwise
    assert isinstance(daemon.processing_error, ValueError)
