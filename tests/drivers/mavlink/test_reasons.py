"""One test per rejection and ignore reason, through the whole decoder; sequence tracking per sender."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest

from alphanav.drivers.mavlink import (
    AccelArrayConfig,
    AngularAccelConfig,
    GpsConfig,
    ImuConfig,
    MavlinkConfig,
    MavlinkDecoder,
    SigningConfig,
)
from alphanav.drivers.mavlink.decoder import EVENTS, IGNORE_REASONS, REJECTION_REASONS
from alphanav.drivers.mavlink.dialect import mavlink
from alphanav.drivers.mavlink.signing import signing_timestamp
from tests.drivers.mavlink.mavsend import KEY, OTHER_KEY, Sender, frame_v2, packed_payload

NOW = 1_700_000_000.0
TICKS = signing_timestamp(NOW)

SENSORS = {
    "imus": (ImuConfig(), ImuConfig(message="SCALED_IMU")),
    "angular_accels": (AngularAccelConfig(),),
    "gps": (GpsConfig(), GpsConfig(message="GPS_INPUT")),
}


def _signed(**kw: object) -> MavlinkConfig:
    return MavlinkConfig(**SENSORS, signing=SigningConfig(key_hex=KEY.hex(), **kw))  # type: ignore[arg-type]


def _cut(frame: bytes) -> bytes:
    return frame[:-4]


def _flip(frame: bytes) -> bytes:
    return frame[:12] + bytes([frame[12] ^ 1]) + frame[13:]


Case = tuple[MavlinkConfig, list[bytes]]
PLAIN = MavlinkConfig(**SENSORS)  # type: ignore[arg-type]


def _case(reason: str) -> Case:
    s = Sender()
    signed = Sender(key=KEY, sign_timestamp=TICKS)
    cases: dict[str, Callable[[], Case]] = {
        "bad_prefix": lambda: (PLAIN, [b"\x00garbage\x01" + s.heartbeat()]),
        "bad_crc": lambda: (PLAIN, [_flip(s.highres_imu(1))]),
        "unknown_message": lambda: (PLAIN, [frame_v2(9999, b"\x01\x02\x03")]),
        "truncated": lambda: (PLAIN, [_cut(s.highres_imu(1))]),
        "bad_length": lambda: (PLAIN, [frame_v2(0, packed_payload("HEARTBEAT") + b"\x00\x00")]),
        "mavlink1": lambda: (PLAIN, [_v1_heartbeat()]),
        "unsigned": lambda: (_signed(), [s.highres_imu(1)]),
        "bad_signature": lambda: (_signed(), [Sender(key=OTHER_KEY, sign_timestamp=TICKS).highres_imu(1)]),
        "signature_replay": lambda: (_signed(), [signed.highres_imu(1)] * 2),
        "signature_stale": lambda: (_signed(), [Sender(key=KEY, sign_timestamp=TICKS - 10**7).highres_imu(1)]),
        "signature_future": lambda: (
            _signed(max_future_s=1.0),
            [Sender(key=KEY, sign_timestamp=TICKS + 10**7).highres_imu(1)],
        ),
        "duplicate": lambda: (PLAIN, [s.heartbeat()] * 2),
        "out_of_order": lambda: (PLAIN, _out_of_order()),
        "conflicting_stream": lambda: (PLAIN, _conflicting()),
        "not_finite": lambda: (PLAIN, [s.angular_acceleration(1, alpha=(0.0, math.nan, 0.0))]),
        "out_of_range": lambda: (PLAIN, [s.angular_acceleration(1, alpha=(0.0, 1e9, 0.0))]),
        "saturated": lambda: (PLAIN, [s.scaled_imu("scaled_imu", 1, (0, -32768, 0), (0, 0, 0))]),
        "sensor_fault": lambda: (PLAIN, [s.angular_acceleration(1, flags=mavlink.ANGULAR_ACCELERATION_FLAGS_FAULT)]),
        "sensor_overrange": lambda: (
            PLAIN,
            [s.angular_acceleration(1, flags=mavlink.ANGULAR_ACCELERATION_FLAGS_OVERRANGE)],
        ),
        "sensor_flags": lambda: (PLAIN, [s.angular_acceleration(1, flags=0x40)]),
        "array_size": lambda: (
            MavlinkConfig(**SENSORS, accel_arrays=(AccelArrayConfig(channels=6),)),  # type: ignore[arg-type]
            [s.send("accel_array", 1, [0.0] * 16, 5, 0, 0)],
        ),
        "missing_accuracy": lambda: (PLAIN, [s.gps_raw_int(1, h_acc=0, eph=0xFFFF)]),
        "missing_altitude": lambda: (PLAIN, [s.gps_input(1, ignore_flags=mavlink.GPS_INPUT_IGNORE_FLAG_ALT)]),
        "time_backwards": lambda: (PLAIN, [s.highres_imu(2000), s.highres_imu(1000)]),
        "time_jump": lambda: (PLAIN, [s.highres_imu(2000), s.highres_imu(2000 + 3_600_000_000)]),
        # ignored
        "other_sender": lambda: (MavlinkConfig(**SENSORS, system_id=9), [s.highres_imu(1)]),  # type: ignore[arg-type]
        "unconfigured_instance": lambda: (PLAIN, [s.highres_imu(1, imu_id=3)]),
        "unsupported_message": lambda: (PLAIN, [s.heartbeat()]),
        "no_update": lambda: (PLAIN, [s.highres_imu(1, fields_updated=0)]),
        "partial_update": lambda: (PLAIN, [s.highres_imu(1, fields_updated=0x01)]),
        "no_fix": lambda: (PLAIN, [s.gps_raw_int(1, fix_type=0)]),
        "unsigned_time": lambda: (
            _signed(accept_unsigned=("SYSTEM_TIME",)),
            [Sender().send("system_time", 1_600_000_000_000_000, 1000)],
        ),
    }
    return cases[reason]()


def _v1_heartbeat() -> bytes:
    s = Sender()
    s.mav.heartbeat_send(2, 12, 0, 0, 4, force_mavlink1=True)
    return s.frames[-1]


def _out_of_order() -> list[bytes]:
    s = Sender()
    frames = [s.heartbeat() for _ in range(3)]
    return [frames[0], frames[2], frames[1]]


def _conflicting() -> list[bytes]:
    """Another sender with the sensor's id and its own counter, interleaved: its second message is refused."""
    real, other = Sender(), Sender()
    other.mav.seq = 100
    r = [real.heartbeat() for _ in range(3)]
    o = [other.heartbeat() for _ in range(2)]
    return [r[0], r[1], o[0], r[2], o[1]]


def _run(case: Case) -> MavlinkDecoder:
    cfg, frames = case
    dec = MavlinkDecoder(cfg, wall_clock=lambda: NOW)
    for k, frame in enumerate(frames):
        dec.feed(frame, 1.0 + 0.001 * k, final=True)
    return dec


@pytest.mark.parametrize("reason", [r for r in REJECTION_REASONS if r != "internal_error"])  # that one: below
def test_each_rejection_reason(reason: str) -> None:
    dec = _run(_case(reason))
    assert dec.rejected.counts[reason] == 1, dec.rejected.snapshot()
    assert reason in dec.rejected.last_detail or reason in ("duplicate", "out_of_order")
    assert dec.health()["rejected"][reason] == 1


@pytest.mark.parametrize("reason", IGNORE_REASONS)
def test_each_ignore_reason_is_not_a_rejection(reason: str) -> None:
    dec = _run(_case(reason))
    assert dec.ignored.snapshot() == {reason: 1}
    assert dec.rejected.total == 0


def test_reasons_and_events_are_stable_snake_case_names() -> None:
    names = REJECTION_REASONS + IGNORE_REASONS + EVENTS
    assert len(set(names)) == len(names)
    assert all(n.replace("_", "").isalnum() and n == n.lower() for n in names)


# -- sequence tracking --------------------------------------------------------------------------------------


def test_a_gap_counts_the_lost_messages_per_sender() -> None:
    s = Sender()
    frames = [s.heartbeat() for _ in range(10)]
    dec = MavlinkDecoder(PLAIN)
    for f in frames[:3] + frames[7:]:
        dec.feed(f, 1.0, final=True)
    sender = dec.health()["senders"]["1/1"]
    assert sender == {"messages": 6, "gaps": 1, "lost": 4, "seq": 9, "conflicting_stream": False}
    assert dec.events["sequence_gap"] == 1 and dec.rejected.total == 0


def test_senders_are_tracked_separately() -> None:
    a, b = Sender(1, 1), Sender(1, 2)
    dec = MavlinkDecoder(PLAIN)
    for _ in range(5):
        dec.feed(a.heartbeat() + b.heartbeat(), 1.0, final=True)
    senders = dec.health()["senders"]
    assert senders["1/1"]["lost"] == senders["1/2"]["lost"] == 0
    assert dec.rejected.total == 0


def test_sample_seq_is_the_unwrapped_sender_sequence() -> None:
    s = Sender()
    dec = MavlinkDecoder(PLAIN)
    seqs = []
    for k in range(600):
        seqs += [x.seq for x in dec.feed(s.angular_acceleration(1000 * (k + 1)), 1.0 + 0.001 * k, final=True)]
    assert seqs == list(range(600))


def test_a_restarted_counter_is_followed_after_a_few_refusals() -> None:
    s = Sender()
    dec = MavlinkDecoder(PLAIN)
    for _ in range(100):
        dec.feed(s.heartbeat(), 1.0, final=True)
    s.mav.seq = 80  # the sender restarted with another counter value: 80 looks older than 99
    accepted_before = dec.messages_accepted
    for _ in range(10):
        dec.feed(s.heartbeat(), 2.0, final=True)
    assert dec.rejected.snapshot() == {"out_of_order": 2}
    assert dec.messages_accepted - accepted_before == 8
    assert dec.events["sequence_restart"] == 1
    s.mav.seq = 20  # more than SEQUENCE_MAX_BEHIND (32) behind: a step forward over a burst loss
    dec.feed(s.heartbeat(), 3.0, final=True)
    assert dec.rejected.snapshot() == {"out_of_order": 2} and dec.events["sequence_gap"] == 1


def test_sequence_checks_can_be_turned_off_for_senders_that_do_not_count() -> None:
    cfg = MavlinkConfig(**SENSORS, check_sequence=False)  # type: ignore[arg-type]
    dec = MavlinkDecoder(cfg)
    s = Sender()
    out = []
    for k in range(5):
        s.mav.seq = 0
        out += dec.feed(s.angular_acceleration(1000 * (k + 1)), 1.0 + 0.001 * k, final=True)
    assert len(out) == 5 and [x.seq for x in out] == [1, 2, 3, 4, 5]
    assert dec.rejected.total == 0


def test_internal_error_is_counted_not_raised_and_the_next_frames_decode(monkeypatch: pytest.MonkeyPatch) -> None:
    """A bug on one frame (injected: no input bytes are known to cause one) is a counted rejection."""
    dec = MavlinkDecoder(PLAIN)
    s = Sender()
    real_sensor, real_framer_feed = dec._sensor, dec.framer.feed
    failures = {"sensor": 1, "framer": 1}

    def once(name: str, real: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            if failures[name]:
                failures[name] -= 1
                raise ZeroDivisionError(f"injected into {name}")
            return real(*args, **kwargs)

        return call

    monkeypatch.setattr(dec, "_sensor", once("sensor", real_sensor))
    monkeypatch.setattr(dec.framer, "feed", once("framer", real_framer_feed))
    assert dec.feed(s.angular_acceleration(1000), 1.0, final=True) == []  # the framer fails
    assert dec.feed(s.angular_acceleration(2000), 1.001, final=True) == []  # the sensor conversion fails
    assert len(dec.feed(s.angular_acceleration(3000), 1.002, final=True)) == 1
    assert dec.rejected.counts["internal_error"] == 2
    assert dec.rejected.last_detail["internal_error"] == "msgid 52600 from 1/1: ZeroDivisionError: injected into sensor"
