"""Unsigned traffic claiming the sensor's own system and component id, with plausible times, interleaved with
the sensor's: counted as ``conflicting_stream``, flagged in health, and the decoder follows the first sender."""

from __future__ import annotations

import pytest

from alphanav.drivers.mavlink import MavlinkConfig, MavlinkDecoder
from tests.drivers.mavlink.mavsend import Sender

N = 200


@pytest.mark.parametrize(("offset_us", "seq_start"), [(300, 100), (-400, 7 + 60), (150, 250)])
def test_an_interleaved_second_sender_is_refused_and_the_first_followed(offset_us: int, seq_start: int) -> None:
    dec = MavlinkDecoder(MavlinkConfig(imus=(), gps=()))
    real, other = Sender(), Sender()  # both system 1, component 1
    for _ in range(7):
        real.heartbeat()  # the sensor has been talking for a while
    other.mav.seq = seq_start % 256
    samples = []
    for k in range(N):
        t_us = 1_000_000 + 1000 * k
        t_rx = 1.0 + 0.001 * k
        samples += dec.feed(real.angular_acceleration(t_us), t_rx, final=True)
        samples += dec.feed(other.angular_acceleration(t_us + offset_us, alpha=(9.0, 9.0, 9.0)), t_rx, final=True)
    health = dec.health()
    refused = health["rejected"].get("conflicting_stream", 0)
    assert refused >= N - 2  # every message of the second sender after the first one, which looked like a gap
    times = [s.time_sensor for s in samples]
    assert times == sorted(times) and len(set(times)) == len(times)  # one consistent time line
    spoofed = [s for s in samples if s.alpha_ib_b == (9.0, 9.0, 9.0)]
    assert len(spoofed) <= 1 and len(samples) >= N - 1
    assert health["conflicting_stream"] is True and health["senders"]["1/1"]["conflicting_stream"] is True
    assert health["events"]["second_counter"] == 1


def test_a_counter_jump_of_the_only_sender_is_no_conflict() -> None:
    dec = MavlinkDecoder(MavlinkConfig(imus=(), gps=()))
    s = Sender()
    n = 0
    for k in range(40):
        if k == 20:
            s.mav.seq = (s.mav.seq + 100) % 256  # a radio fade of 100 messages, or a restart
        n += len(dec.feed(s.angular_acceleration(1_000_000 + 1000 * k), 1.0 + 0.001 * k, final=True))
    assert n == 40 and dec.rejected.total == 0 and dec.health()["conflicting_stream"] is False
