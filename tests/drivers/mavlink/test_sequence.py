"""The per-sender MAVLink sequence counter: a burst loss of more than half the counter's range is a gap."""

from __future__ import annotations

import pytest

from alphanav.drivers.mavlink import MavlinkConfig, MavlinkDecoder
from tests.drivers.mavlink.mavsend import Sender


@pytest.mark.parametrize("lost", [1, 127, 128, 200, 222])
def test_a_burst_loss_is_counted_as_lost_and_costs_no_good_message(lost: int) -> None:
    dec = MavlinkDecoder(MavlinkConfig())
    s = Sender()
    n = 0
    for k in range(10):
        n += len(dec.feed(s.angular_acceleration(1_000_000 + 1000 * k), 1.0 + 0.001 * k, final=True))
    s.mav.seq = (s.mav.seq + lost) % 256  # `lost` messages never arrive (a radio fade, a full queue)
    for k in range(10, 20):
        t_rx = 1.0 + 0.001 * (k + lost)
        n += len(dec.feed(s.angular_acceleration(1_000_000 + 1000 * (k + lost)), t_rx, final=True))
    assert n == 20
    assert dec.rejected.total == 0
    sender = dec.health()["senders"]["1/1"]
    assert (sender["gaps"], sender["lost"]) == (1, lost)


@pytest.mark.parametrize("behind", [1, 32])
def test_a_message_a_few_behind_is_still_out_of_order(behind: int) -> None:
    dec = MavlinkDecoder(MavlinkConfig())
    s = Sender()
    frames = [s.heartbeat() for _ in range(40)]
    for k, f in enumerate(frames):
        dec.feed(f, 1.0 + 0.001 * k, final=True)
    dec.feed(frames[-1 - behind], 1.1, final=True)
    assert dec.rejected.snapshot() == {"out_of_order": 1}
