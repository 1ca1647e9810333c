"""The live CAN source on python-can's virtual bus: reading, receive times, filters, failures and reopening."""

from __future__ import annotations

import itertools
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import replace

import can
import pytest

from alphanav.drivers.base import LinkState
from alphanav.drivers.can import BusConfig, CanConfig, CanDecoder, CanSource, open_bus
from alphanav.estimator.samples import Sample
from tests.drivers.can_frames import ScheduledSender, gps_fix, imu_epoch


@pytest.fixture
def channel() -> str:
    return f"test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def sender(channel: str) -> Iterator[ScheduledSender]:
    with ScheduledSender(channel) as bus:  # stamps on a schedule: a preempted test thread cannot split an epoch
        yield bus


def _config(channel: str, **bus: object) -> CanConfig:
    return CanConfig(source="live", bus=BusConfig(interface="virtual", channel=channel, **bus))  # type: ignore[arg-type]


def _poll_until(src: CanSource | object, n: int, timeout_s: float = 5.0) -> list[Sample]:
    out: list[Sample] = []
    end = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < end:
        out.extend(src.poll(0.05))  # type: ignore[attr-defined]
    return out


def _strip_receive(samples: list[Sample]) -> list[Sample]:
    return [replace(s, time_receive=0.0) for s in samples]


def test_live_samples_equal_the_decoder_on_the_same_frames(channel: str, sender: ScheduledSender) -> None:
    frames = [m for k in range(20) for m in imu_epoch(k, 1000 * k)] + gps_fix(1, 5000)
    t0 = time.monotonic()
    with CanSource(_config(channel)) as src:
        for m in frames:
            sender.send(m)
        got = _poll_until(src, 61)
        t1 = time.monotonic()
        health = src.health()
    assert len(got) == 61
    expected = CanDecoder(CanConfig(source="live")).decode((m, 0.0) for m in frames)
    assert _strip_receive(got) == _strip_receive(expected)
    # receive times: the frames' wall-clock stamps moved onto the monotonic clock
    assert all(t0 - 0.01 <= s.time_receive <= t1 + 0.01 for s in got), (t0, t1, [s.time_receive for s in got])
    assert health.link is LinkState.UP and health.opens == 1
    assert health.detail["bus"]["timestamp_fallbacks"] == 0  # type: ignore[index]
    assert health.frames == len(frames) and health.rejected == {}


def test_kernel_filters_keep_unmapped_ids_away(channel: str, sender: ScheduledSender) -> None:
    stray = can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x00")
    for filtered, expected in ((True, {}), (False, {"unknown_id": 1})):
        with CanSource(_config(channel, kernel_filters=filtered)) as src:
            sender.send(stray)
            for m in imu_epoch(1, 1000):
                sender.send(m)
            assert len(_poll_until(src, 3)) == 3
            assert src.health().rejected == expected
            assert src.health().detail["bus"]["kernel_filters"] is filtered  # type: ignore[index]


def test_a_bus_that_fails_is_reported_and_reopened_with_pending_epochs_flushed_and_counters_reset(
    channel: str, sender: ScheduledSender
) -> None:
    opened: list[can.BusABC] = []

    def factory(cfg: BusConfig, filters: list | None) -> can.BusABC:
        opened.append(open_bus(cfg, filters))
        return opened[-1]

    with CanSource(_config(channel, reopen_initial_s=0.05), bus_factory=factory) as src:
        for m in imu_epoch(1, 1000) + imu_epoch(2, 2000)[:1]:  # epoch 2 is cut off by the failure
            sender.send(m)
        assert [s.seq for s in _poll_until(src, 3)] == [1, 1, 1]
        opened[0].shutdown()  # the interface goes away under the reader
        assert src.poll(0.05) == []
        health = src.health()
        assert health.link is LinkState.DOWN and health.failures == 1
        assert "receive failed: CanOperationError" in health.last_error
        for m in imu_epoch(3, 3000):  # sent while down: lost with the closed bus
            sender.send(m)
        time.sleep(0.06)
        src.poll(0.0)  # reopens
        for m in imu_epoch(4, 4000):
            sender.send(m)
        got = _poll_until(src, 3)
        health = src.health()
    # the counters started over at the reopen (epochs lost in an outage are not counted by a counter that may
    # have wrapped); seq goes on increasing: epoch 2 had begun for the angular acceleration only
    assert [s.seq for s in got] == [3, 2, 2]
    assert health.link is LinkState.UP and health.opens == 2
    assert health.rejected == {"incomplete_epoch": 1}  # the half epoch, flushed at the reopen
    assert health.detail["groups"]["angular_rate"]["sequence_resyncs"] == 1  # type: ignore[index]
    assert health.detail["groups"]["angular_rate"]["lost_epochs"] == 0  # type: ignore[index]


def test_open_failures_back_off_exponentially_and_never_raise(channel: str) -> None:
    attempts: list[float] = []

    def flaky(cfg: BusConfig, filters: list | None) -> can.BusABC:
        attempts.append(time.monotonic())
        if len(attempts) <= 3:
            raise OSError(19, "No such device")
        return open_bus(cfg, filters)

    with CanSource(_config(channel, reopen_initial_s=0.02, reopen_max_s=0.05), bus_factory=flaky) as src:
        assert src.health().link is LinkState.DOWN
        end = time.monotonic() + 3.0
        while src.health().link is not LinkState.UP and time.monotonic() < end:
            assert src.poll(0.01) == []
        health = src.health()
    assert health.link is LinkState.UP and health.failures == 3 and health.opens == 1
    assert "open failed: OSError" in health.last_error
    gaps = [b - a for a, b in itertools.pairwise(attempts)]
    assert gaps[0] >= 0.02 and gaps[1] >= 0.04 and gaps[2] >= 0.05  # 0.02, 0.04, then capped at 0.05


def test_an_unknown_interface_is_a_configuration_error_at_start_up() -> None:
    with pytest.raises(ValueError, match="'no_such_interface' is not a python-can interface"):
        CanSource(CanConfig(bus=BusConfig(interface="no_such_interface")))


def test_a_missing_socketcan_device_is_a_reported_failure_not_an_exception() -> None:
    """Here the kernel has no CAN at all (errno 97) or no such device: either way, health says so."""
    cfg = CanConfig(bus=BusConfig(interface="socketcan", channel="nosuchcan7", reopen_initial_s=0.01))
    with CanSource(cfg) as src:
        assert src.poll(0.02) == []
        bus = src.health()
        assert bus.link is LinkState.DOWN and bus.failures >= 1
        assert bus.last_error.startswith("open failed")


def test_bus_off_error_frame_reopens_the_bus_and_recovery_is_seen(channel: str, sender: ScheduledSender) -> None:
    cfg = _config(channel, error_frames="socketcan", reopen_initial_s=0.02, kernel_filters=False)
    with CanSource(cfg) as src:
        sender.send(can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8)))
        assert src.poll(1.0) == []  # returns after the batch that held the error frame
        health = src.health()
        assert health.detail["bus_errors"]["state"] == "bus_off"  # type: ignore[index]
        assert health.link is LinkState.DOWN and "bus off" in health.last_error
        time.sleep(0.03)
        src.poll(0.0)  # reopened
        for m in imu_epoch(1, 1000):
            sender.send(m)
        assert len(_poll_until(src, 3)) == 3
        health = src.health()
    assert health.opens == 2
    assert health.detail["bus_errors"]["state"] == "error_active"  # type: ignore[index]  # frames flow again
    assert health.rejected == {"error_frame": 1}


def test_implausible_frame_timestamps_fall_back_to_the_host_receive_time(channel: str) -> None:
    with (
        can.Bus(interface="virtual", channel=channel, ignore_config=True, preserve_timestamps=True) as raw_sender,
        CanSource(_config(channel)) as src,
    ):
        t0 = time.monotonic()
        for m in imu_epoch(1, 1000, timestamp=12.5):  # seconds since some device's power-up, not epoch time
            raw_sender.send(m)
        got = _poll_until(src, 3)
        assert all(s.time_receive >= t0 for s in got)
        assert src.health().detail["bus"]["timestamp_fallbacks"] == 6  # type: ignore[index]


def test_close_flushes_pending_epochs_and_stops_a_blocked_poll(channel: str, sender: ScheduledSender) -> None:
    src = CanSource(_config(channel))
    sender.send(imu_epoch(1, 1000)[0])
    assert _poll_until(src, 1, timeout_s=0.2) == []
    result: list[list[Sample]] = []
    reader = threading.Thread(target=lambda: result.append(src.poll(0.5)))
    reader.start()
    time.sleep(0.05)
    src.close()  # from another thread, while the reader waits in recv
    reader.join(2.0)
    assert not reader.is_alive() and result == [[]]
    assert src.poll(0.1) == []  # closed: returns at once, nothing raised
    health = src.health()
    assert health.link is LinkState.CLOSED
    assert health.rejected == {"incomplete_epoch": 1}  # the half epoch is counted, not lost


class _SlowDecode(CanSource):
    """Widens the window between reading frames and decoding them (a thread switch can fall there)."""

    def _decode(self, frames: list[can.Message], out: list[Sample]) -> None:
        time.sleep(0.2)
        super()._decode(frames, out)


def test_close_waits_for_a_running_poll_to_decode_what_it_read_then_flushes(
    channel: str, sender: ScheduledSender
) -> None:
    src = _SlowDecode(_config(channel))
    for m in imu_epoch(1, 1000) + imu_epoch(2, 2000)[:3]:  # one epoch and half of the next
        sender.send(m)
    result: list[list[Sample]] = []
    reader = threading.Thread(target=lambda: result.append(src.poll(0.1)))
    reader.start()
    time.sleep(0.1)  # the reader is decoding now
    src.close()
    reader.join(2.0)
    assert not reader.is_alive() and len(result[0]) == 4  # epoch 1, and epoch 2's angular acceleration
    dec = src.decoder
    assert dec.parts_pending == 0 and dec.parts_received == 9
    assert dec.rejections.snapshot() == {"incomplete_epoch": 1}  # ACCEL_XY of epoch 2, flushed by close()
