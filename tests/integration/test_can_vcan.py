"""The CAN driver on a real SocketCAN ``vcan0``, with can-utils as the peer.

These run where the kernel has CAN: inside the VM of ``tools/vcan_vm.py`` (``python -m alphanav.tools.check`` does that
when this kernel has none), or directly on a machine with vcan (as root, ``vcan0`` is created when missing):

    python -m alphanav.tools.vcan_vm -- /path/to/python -m pytest -m vcan tests/integration

Without AF_CAN they skip, unless ``ALPHANAV_REQUIRE_VCAN=1`` (set by the check stage), where they fail.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator

import can
import pytest

from alphanav.drivers.base import LinkState
from alphanav.drivers.can import BusConfig, CanConfig, CanSource
from alphanav.drivers.can.config import ALPHANAV_SIGNALS
from alphanav.estimator.samples import Sample
from alphanav.tools.check import kernel_has_can
from tests.drivers.can_frames import imu_epoch
from tests.drivers.can_golden import EXPECTED, LOG, SOURCE, records, without_receive_time

pytestmark = pytest.mark.vcan

CHANNEL = "vcan0"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


@pytest.fixture(scope="module", autouse=True)
def vcan0() -> Iterator[None]:
    """A vcan0 that is up (created, as root, when missing)."""
    if not kernel_has_can():
        message = "this kernel has no AF_CAN: run these tests through `python -m alphanav.tools.vcan_vm -- ...`"
        if os.environ.get("ALPHANAV_REQUIRE_VCAN") == "1":
            pytest.fail(message)
        pytest.skip(message)
    for tool in ("canplayer", "cansend"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} is missing: apt-get install can-utils")
    if not os.path.exists(f"/sys/class/net/{CHANNEL}"):
        _ip("link", "add", "dev", CHANNEL, "type", "vcan")
    _ip("link", "set", "up", CHANNEL)
    yield


def _config(**bus: object) -> CanConfig:
    return CanConfig(source=SOURCE, bus=BusConfig(interface="socketcan", channel=CHANNEL, **bus))  # type: ignore[arg-type]


def _cansend_config(**bus: object) -> CanConfig:
    """For frames sent by cansend: one process per frame, which in the VM (TCG) puts the frames of one epoch far
    more than ``epoch_timeout_s`` (50 ms) apart; a sensor sends them back to back."""
    return dataclasses.replace(_config(**bus), signals=ALPHANAV_SIGNALS.with_triads(epoch_timeout_s=60.0))


def _poll_until(src: CanSource, done: Callable[[list[Sample]], bool], timeout_s: float) -> list[Sample]:
    out: list[Sample] = []
    end = time.monotonic() + timeout_s
    while not done(out) and time.monotonic() < end:
        out.extend(src.poll(0.1))
    return out


def _cansend(*frames: can.Message) -> None:
    for m in frames:
        ident = f"{m.arbitration_id:08X}" if m.is_extended_id else f"{m.arbitration_id:03X}"
        subprocess.run(["cansend", CHANNEL, f"{ident}#{bytes(m.data).hex()}"], check=True, timeout=30)


def test_canplayer_replay_onto_vcan0_decodes_like_the_log_on_the_host() -> None:
    golden = json.loads(EXPECTED.read_text())  # the same log decoded on the host (tests/drivers test it)
    expected = without_receive_time(golden["samples"])
    t0 = time.monotonic()
    # canplayer keeps the log's pace, but in the emulated VM on a loaded host it can stall inside an epoch for longer
    # than epoch_timeout_s (50 ms): the frames arrive, the epoch would time out. The comparison is about decoding,
    # not the VM's speed, so the triads get the relaxed timeout of the cansend tests. Likewise the reader, starved
    # on a loaded host, fell behind canplayer by more than the default receive buffer holds (about 300 frames) and
    # the kernel dropped frames: the buffer holds the whole log (1,296 frames), so the reader's pace cannot matter.
    with CanSource(_cansend_config(kernel_filters=False, receive_buffer_bytes=4 << 20)) as src:
        player = subprocess.Popen(["canplayer", "-I", str(LOG)])
        try:
            got = _poll_until(src, lambda out: len(out) >= len(expected), timeout_s=90.0)
            got += src.poll(0.2)  # anything after the last expected sample would be a mistake
        finally:
            assert player.wait(timeout=60) == 0
        src.close()  # flushes: the log ends on a complete epoch, so nothing is pending
        health = src.health()
    assert health.counts["kernel_dropped"] == 0, health
    assert records(got, receive_time=False) == expected
    assert health.rejected == golden["rejections"]
    assert health.frames == golden["frames"]
    assert all(t0 <= s.time_receive <= time.monotonic() for s in got)  # host receive times, monotonic clock
    assert health.detail["bus"]["timestamp_fallbacks"] == 0  # type: ignore[index]  # the kernel's stamps were used


def test_cansend_frames_are_received_and_decoded_with_kernel_filters() -> None:
    epoch = imu_epoch(7, 123_000, omega=(0.5, -0.25, 1.0))
    stray = [
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01"),  # an unmapped id
        can.Message(arbitration_id=0x105, is_extended_id=True, data=bytes(epoch[5].data)),  # extended 0x105
    ]
    with CanSource(_cansend_config(kernel_filters=True)) as src:
        _cansend(*stray, *epoch)
        got = _poll_until(src, lambda out: len(out) >= 3, timeout_s=30.0)
        health = src.health()
    assert [type(s).__name__ for s in got] == ["AngularAcceleration", "SpecificForce", "AngularRate"]
    assert got[2].omega_ib_b == pytest.approx((0.5, -0.25, 1.0), abs=2.5e-6)  # type: ignore[union-attr]
    assert (got[2].seq, got[2].time_sensor) == (7, 0.123)
    assert health.rejected == {}  # the kernel dropped the stray frames before the decoder saw them
    assert health.frames == 6
    with CanSource(_config(kernel_filters=False)) as src:
        _cansend(*stray)
        _poll_until(src, lambda out: src.decoder.frames >= 2, timeout_s=30.0)
        assert src.health().rejected == {"id_type_mismatch": 1, "unknown_id": 1}


def test_interface_down_and_away_is_reported_and_the_driver_resumes() -> None:
    cfg = _cansend_config(reopen_initial_s=0.05, reopen_max_s=0.4)
    with CanSource(cfg) as src:
        _cansend(*imu_epoch(1, 1000))
        assert len(_poll_until(src, lambda out: len(out) >= 3, timeout_s=30.0)) == 3

        _ip("link", "set", "down", CHANNEL)
        _poll_until(src, lambda out: src.health().failures >= 1, timeout_s=10.0)
        down = src.health()
        assert down.link is LinkState.DOWN and "Network is down" in down.last_error
        _ip("link", "set", "up", CHANNEL)
        _poll_until(src, lambda out: src.health().link is LinkState.UP, timeout_s=10.0)
        time.sleep(0.2)
        src.poll(0.3)  # a reopen made while the interface was still down fails once more, then succeeds
        _poll_until(src, lambda out: src.health().link is LinkState.UP, timeout_s=10.0)
        _cansend(*imu_epoch(2, 2000))
        after_down = _poll_until(src, lambda out: len(out) >= 3, timeout_s=30.0)

        _ip("link", "del", "dev", CHANNEL)
        _poll_until(src, lambda out: src.health().link is LinkState.DOWN, timeout_s=10.0)
        _poll_until(src, lambda out: "No such device" in src.health().last_error, timeout_s=10.0)
        gone = src.health()
        _ip("link", "add", "dev", CHANNEL, "type", "vcan")
        _ip("link", "set", "up", CHANNEL)
        _poll_until(src, lambda out: src.health().link is LinkState.UP, timeout_s=10.0)
        _cansend(*imu_epoch(3, 3000))
        after_gone = _poll_until(src, lambda out: len(out) >= 3, timeout_s=30.0)
        health = src.health()
    assert [s.seq for s in after_down] == [2, 2, 2]
    assert "No such device" in gone.last_error
    assert [s.seq for s in after_gone] == [3, 3, 3]
    assert health.opens >= 3 and health.failures >= 2
    assert health.rejected == {}  # the decoder's state survived: no gap, no duplicate


def test_frames_the_kernel_drops_for_a_full_receive_buffer_are_counted() -> None:
    """A reader too slow for its bus (here: not reading at all while 1,000 frames arrive) loses frames in the
    kernel; every frame sent is either received or counted as ``kernel_overflow``."""
    sent = 1000  # the kernel's per-CPU backlog (netdev_max_backlog) is 1000 as well: vcan delivers within send()
    with CanSource(_config(receive_buffer_bytes=1, kernel_filters=False)) as src:
        assert src.health().detail["bus"]["receive_buffer_bytes"] > 0
        with can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True) as tx:
            for i in range(sent):
                tx.send(can.Message(arbitration_id=0x7F0, data=i.to_bytes(2, "little"), is_extended_id=False))
        src.poll(0.5)  # one poll reads every frame the buffer held (up to max_batch, 2000)
        health = src.health()
    dropped = health.counts["kernel_dropped"]
    assert dropped > 0 and health.rejected["kernel_overflow"] == dropped
    assert health.frames + dropped == sent, health
