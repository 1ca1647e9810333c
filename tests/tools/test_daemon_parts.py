"""Smaller parts of the daemon: structured log lines, real-time settings and their messages, status figures,
the pipeline's timeouts and counters."""

from __future__ import annotations

import io
import logging
import os
import sys

import pytest

from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.health import Health
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, SpecificForce
from alphanav.estimator.state import Mode
from alphanav.tools.daemon import logs, realtime
from alphanav.tools.daemon.config import RealtimeConfig
from alphanav.tools.daemon.pipeline import Pipeline, percentile
from alphanav.tools.daemon.status import RateMeter, latency_counters, status_line
from tests.integration.daemon_process import parse_line


def test_log_lines_are_key_value_pairs_that_parse_back(monkeypatch: pytest.MonkeyPatch) -> None:
    stream = io.StringIO()
    monkeypatch.delenv("JOURNAL_STREAM", raising=False)
    handler = logs.setup("info", stream=stream)
    try:
        logs.event(logs.NOTICE, "started", config="/etc/alphanav/a b.toml", sources="imu:can,px4:mavlink", rate=999.5)
        logs.event(logging.DEBUG, "hidden")
        logging.getLogger("alphanav.bridge.publisher").warning('state dropped (queue_full): "x"')
    finally:
        logging.getLogger().removeHandler(handler)
    first, second = stream.getvalue().splitlines()
    assert first.startswith("ts=") and first.endswith(
        'config="/etc/alphanav/a b.toml" sources=imu:can,px4:mavlink rate=999.5'
    )
    fields = parse_line(first)
    assert (fields["level"], fields["event"], fields["config"]) == ("notice", "started", "/etc/alphanav/a b.toml")
    other = parse_line(second)
    assert other["logger"] == "alphanav.bridge.publisher" and other["msg"] == 'state dropped (queue_full): "x"'
    assert logs.level_name("notice", 1) == "info" and logs.level_name("notice", 5) == "debug"


def test_under_journald_lines_carry_the_syslog_priority_and_no_time_stamp(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("JOURNAL_STREAM", "8:1234")
    stream = io.StringIO()
    handler = logs.setup("notice", stream=stream)
    try:
        logs.event(logs.NOTICE, "ready", seq=0)
        logs.event(logging.WARNING, "source_timeout", source="imu")
    finally:
        logging.getLogger().removeHandler(handler)
    assert stream.getvalue().splitlines() == [
        "<5>level=notice event=ready seq=0",
        "<4>level=warning event=source_timeout source=imu",
    ]


def test_the_default_handler_writes_to_the_stderr_of_the_moment_not_a_closed_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A command run inside another program (the tests, under pytest's capture) sets logging up with the
    ``sys.stderr`` of that moment; a record logged once that stream is closed must not fail in the handler."""
    monkeypatch.delenv("JOURNAL_STREAM", raising=False)
    errors: list[str] = []
    monkeypatch.setattr(logging, "raiseExceptions", True)
    first, second = io.StringIO(), io.StringIO()
    monkeypatch.setattr(sys, "stderr", first)
    handler = logs.setup("notice")
    monkeypatch.setattr(handler, "handleError", lambda record: errors.append(record.getMessage()))
    try:
        logs.event(logs.NOTICE, "one")
        first.close()  # the captured stream of the test that ran the command
        monkeypatch.setattr(sys, "stderr", second)
        logs.event(logs.NOTICE, "two")
    finally:
        logging.getLogger().removeHandler(handler)
    assert errors == []
    assert second.getvalue().endswith("level=notice event=two\n") and "one" not in second.getvalue()


def test_sched_fifo_refused_is_reported_with_how_to_allow_it(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)  # a kernel that refuses (no real one can be made to)
    message = realtime.probe_fifo(50)
    assert message is not None
    assert message.startswith("realtime.sched_fifo_priority = 50: not permitted (Operation not permitted; ")
    assert "AmbientCapabilities=CAP_SYS_NICE" in message and "LimitRTPRIO=50" in message
    with pytest.raises(realtime.RealtimeError, match=r"\(realtime.required = true\)"):
        realtime.apply(RealtimeConfig(sched_fifo_priority=50, required=True))
    assert realtime.apply(RealtimeConfig(sched_fifo_priority=50)) == [message]
    assert realtime.probe_fifo(0) is None and realtime.enter_fifo(0) is None


def test_cpu_affinity_is_applied_to_the_process() -> None:
    before = os.sched_getaffinity(0)
    try:
        cpu = min(before)
        assert realtime.apply_affinity(RealtimeConfig(cpu_affinity=(cpu,))) is None
        assert os.sched_getaffinity(0) == {cpu}
    finally:
        os.sched_setaffinity(0, before)


def test_status_figures() -> None:
    assert percentile([], 0.5) is None
    assert percentile([3.0, 1.0, 2.0, 4.0], 0.5) == 2.0 and percentile([1.0, 2.0], 0.99) == 2.0
    assert latency_counters([0.0004, 0.0005, 0.0030]) == {
        "latency_p50_us": 500,
        "latency_p99_us": 3000,
        "latency_max_us": 3000,
    }
    meter = RateMeter()
    assert meter.update(10.0, {"imu": 0}) == {}
    assert meter.update(10.5, {"imu": 500}) == {"imu": 1000.0}
    line = status_line(
        mode="AAINS",
        states=1234,
        rates={"estimator": 1000.0, "imu": 3000.0},
        sources=[("imu", "up"), ("px4", "timeout")],
        health_names=["dead_reckoning"],
        latency={"latency_p50_us": 420, "latency_p99_us": 1900},
    )
    assert line == (
        "AAINS 1000 Hz, 1234 states; imu 3000/s up; px4 0/s timeout; health dead_reckoning; "
        "latency p50 0.42 ms p99 1.90 ms"
    )


def test_pipeline_timeouts_and_counters() -> None:
    emitted: list[float] = []
    est = Estimator(EstimatorConfig(mode=Mode.AAINS, use_gps=False))
    pipe = Pipeline(
        est, ["imu", "gps"], [0], lambda s, t: emitted.append(t), window_s=0.002, max_hold_s=0.05, source_timeout_s=0.5
    )
    z, g = (0.0, 0.0, 0.0), (0.0, 0.0, -9.8)
    assert pipe.timed_out(100.0) == []  # nothing received yet: no clock to time out against
    for k in range(1500):
        t = k * 1e-3
        host = 100.0 + t
        batch = [AngularAcceleration(t, z, time_receive=host), SpecificForce(t, g, time_receive=host)]
        pipe.feed(0, [*batch, AngularRate(t, z, time_receive=host)], host)
    pipe.feed(1, [GpsFix(0.5, 0.5, 0.6, 1.0, 1.0, 1.0)], 100.6)
    assert pipe.states == len(emitted) > 400  # levelling took the first second
    assert emitted[-1] == pytest.approx(101.499)  # the receive time of the sample that completed the epoch
    assert pipe.timed_out(101.7) == [1] and pipe.timed_out(102.2) == [0, 1]  # silent 1.1 s, then both
    assert not pipe.imu_timed_out()
    counters = pipe.counters()
    assert counters["imu"] == {
        "samples.specific_force": 1500,
        "samples.angular_acceleration": 1500,
        "samples.angular_rate": 1500,
        "samples": 4500,
    }
    assert counters["gps"] == {"samples.gps": 1, "samples": 1, "late": 1}


def test_the_pipeline_sets_imu_timeout_while_an_imu_source_is_silent() -> None:
    """The daemon and the replay both emit through the pipeline: the bit is the same in both."""
    states: list = []
    est = Estimator(EstimatorConfig(mode=Mode.AAINS, use_gps=False))
    pipe = Pipeline(
        est, ["imu", "gyro"], [0, 1], lambda s, t: states.append(s), window_s=0.002, max_hold_s=0.05,
        source_timeout_s=0.5,
    )  # fmt: skip
    z, g = (0.0, 0.0, 0.0), (0.0, 0.0, -9.8)
    for k in range(3000):
        t = k * 1e-3
        host = 100.0 + t
        pipe.feed(0, [AngularAcceleration(t, z, time_receive=host), SpecificForce(t, g, time_receive=host)], host)
        if k < 2000:  # the gyro source stops at 2 s
            pipe.feed(1, [AngularRate(t, z, time_receive=host)], host)
    flagged = [s.time for s in states if s.health & Health.IMU_TIMEOUT]
    # flagged from 0.5 s after its last sample (state times lag the host time by the epochs pending) to the end
    assert flagged and min(flagged) == pytest.approx(2.5, abs=0.005) and max(flagged) == states[-1].time
    assert all(s.health & Health.IMU_TIMEOUT for s in states if s.time >= 2.505)
    assert pipe.latest is states[-1] and pipe.latest.health & Health.IMU_TIMEOUT
