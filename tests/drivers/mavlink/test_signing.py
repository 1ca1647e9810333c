"""MAVLink 2 signing enforced: signed accepted; unsigned, wrong key, replayed, stale and forged refused; the
genuine stream is never locked out."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from alphanav.drivers.mavlink import MavlinkConfig, MavlinkDecoder, SigningConfig
from alphanav.drivers.mavlink.dialect import mavlink
from alphanav.drivers.mavlink.signing import SignatureVerifier, signing_timestamp
from tests.drivers.mavlink.mavsend import KEY, OTHER_KEY, Sender

NOW_UNIX = 1_700_000_000.0
NOW_TICKS = signing_timestamp(NOW_UNIX)


def _decoder(**signing: object) -> MavlinkDecoder:
    cfg = MavlinkConfig(signing=SigningConfig(key_hex=KEY.hex(), **signing))  # type: ignore[arg-type]
    return MavlinkDecoder(cfg, wall_clock=lambda: NOW_UNIX)


def _feed(dec: MavlinkDecoder, frame: bytes, t: float = 1.0) -> int:
    return len(dec.feed(frame, t, final=True))


def _with_timestamp(frame: bytes, ticks: int) -> bytes:
    """The frame with its signing timestamp rewritten (the signature then no longer matches)."""
    return frame[:-12] + ticks.to_bytes(6, "little") + frame[-6:]


def test_signed_messages_are_accepted_and_advance_the_stream() -> None:
    dec = _decoder()
    s = Sender(key=KEY, sign_timestamp=NOW_TICKS)
    assert _feed(dec, s.angular_acceleration(1_000_000)) == 1
    assert _feed(dec, s.angular_acceleration(1_001_000), 1.001) == 1
    health = dec.health()
    assert health["rejected"] == {}
    assert health["signing"]["accepted"] == 2
    assert health["signing"]["streams"] == {"0/1/1": NOW_TICKS + 1}  # pymavlink adds 1 per message


def test_unsigned_message_is_refused() -> None:
    dec = _decoder()
    assert _feed(dec, Sender().angular_acceleration(1_000_000)) == 0
    assert dec.rejected.snapshot() == {"unsigned": 1}


def test_unsigned_message_in_the_accept_list_passes() -> None:
    dec = _decoder(accept_unsigned=("HEARTBEAT",))
    assert _feed(dec, Sender().heartbeat()) == 0
    assert dec.rejected.total == 0 and dec.ignored_types["HEARTBEAT"] == 1
    assert _feed(dec, Sender().angular_acceleration(5)) == 0
    assert dec.rejected.snapshot() == {"unsigned": 1}


def test_wrong_key_is_a_bad_signature() -> None:
    dec = _decoder()
    assert _feed(dec, Sender(key=OTHER_KEY, sign_timestamp=NOW_TICKS).angular_acceleration(1_000_000)) == 0
    assert dec.rejected.snapshot() == {"bad_signature": 1}


def test_a_replayed_message_is_refused() -> None:
    dec = _decoder()
    frame = Sender(key=KEY, sign_timestamp=NOW_TICKS).angular_acceleration(1_000_000)
    assert _feed(dec, frame) == 1
    assert _feed(dec, frame, 2.0) == 0
    assert dec.rejected.snapshot() == {"signature_replay": 1}


def test_a_recorded_stream_played_back_later_is_stale() -> None:
    """A validly signed stream from more than a minute before start-up: a recording, not a live sender."""
    dec = _decoder()
    old = Sender(key=KEY, sign_timestamp=NOW_TICKS - 61 * 100_000).angular_acceleration(1_000_000)
    assert _feed(dec, old) == 0
    assert dec.rejected.snapshot() == {"signature_stale": 1}


def test_far_future_timestamp_refused_when_a_limit_is_configured() -> None:
    dec = _decoder(max_future_s=60.0)
    future = Sender(key=KEY, sign_timestamp=NOW_TICKS + 3600 * 100_000).angular_acceleration(1_000_000)
    assert _feed(dec, future) == 0
    assert dec.rejected.snapshot() == {"signature_future": 1}
    assert _feed(dec, Sender(key=KEY, sign_timestamp=NOW_TICKS).angular_acceleration(1_000_000)) == 1


@pytest.mark.parametrize("forgery", ["bad_signature", "wrong_key", "unsigned"])
def test_a_far_future_forgery_does_not_lock_the_genuine_stream_out(forgery: str) -> None:
    dec = _decoder()
    genuine = Sender(key=KEY, sign_timestamp=NOW_TICKS)
    assert _feed(dec, genuine.angular_acceleration(1_000_000)) == 1
    far = NOW_TICKS + 10 * 365 * 86400 * 100_000  # ten years ahead
    if forgery == "bad_signature":  # a genuine frame with its timestamp moved to the future
        forged = _with_timestamp(genuine.angular_acceleration(1_001_000), far)
        genuine.mav.seq = (genuine.mav.seq - 1) % 256  # the forger reused a sequence number
    elif forgery == "wrong_key":
        forged = Sender(key=OTHER_KEY, sign_timestamp=far).angular_acceleration(1_001_000)
    else:
        forged = Sender().angular_acceleration(1_001_000)
    assert _feed(dec, forged, 1.001) == 0
    assert dec.rejected.total == 1 and next(iter(dec.rejected.counts)) in ("bad_signature", "unsigned")
    # the genuine sender goes on: every message still accepted
    for k in range(5):
        assert _feed(dec, genuine.angular_acceleration(1_002_000 + 1000 * k), 1.002 + 0.001 * k) == 1
    assert dec.rejected.total == 1
    assert dec.verifier is not None and dec.verifier.timestamp < far


def test_pymavlink_own_signing_is_locked_out_by_such_a_forgery() -> None:
    """Why the driver verifies signatures itself: pymavlink 2.4.50 stores the timestamp before it checks the
    signature, so one forged far-future message makes it refuse the genuine stream."""
    genuine = Sender(key=KEY, sign_timestamp=NOW_TICKS)
    receiver = mavlink.MAVLink(None)
    receiver.robust_parsing = True
    receiver.signing.secret_key = KEY
    assert receiver.parse_char(genuine.angular_acceleration(1)).get_type() == "ANGULAR_ACCELERATION"
    forged = _with_timestamp(genuine.angular_acceleration(2), NOW_TICKS + 10**12)
    assert receiver.parse_char(forged).get_type() == "BAD_DATA"
    assert receiver.parse_char(genuine.angular_acceleration(3)).get_type() == "BAD_DATA"  # locked out


def test_forged_traffic_does_not_disturb_sequence_tracking() -> None:
    dec = _decoder()
    genuine = Sender(key=KEY, sign_timestamp=NOW_TICKS)
    assert _feed(dec, genuine.angular_acceleration(1_000_000)) == 1
    forger = Sender(key=OTHER_KEY, sign_timestamp=NOW_TICKS)
    forger.mav.seq = 200
    for k in range(5):
        _feed(dec, forger.angular_acceleration(1_000_500 + k))
    assert _feed(dec, genuine.angular_acceleration(1_001_000), 1.001) == 1
    assert dec.health()["senders"]["1/1"]["lost"] == 0


def test_streams_are_per_link_system_and_component() -> None:
    dec = _decoder()
    a = Sender(1, 1, key=KEY, link_id=0, sign_timestamp=NOW_TICKS)
    b = Sender(1, 1, key=KEY, link_id=1, sign_timestamp=NOW_TICKS - 50)  # older clock, other link: fine
    b.mav.seq = 1  # the same sender's counter, continued over its second link
    assert _feed(dec, a.heartbeat()) == 0 and _feed(dec, b.heartbeat()) == 0
    assert dec.rejected.total == 0
    assert set(dec.health()["signing"]["streams"]) == {"0/1/1", "1/1/1"}


def test_replay_of_a_log_accepts_old_timestamps() -> None:
    """In log replay the recording's timestamps are old by nature: only their order is checked."""
    cfg = MavlinkConfig(signing=SigningConfig(key_hex=KEY.hex()))
    dec = MavlinkDecoder(cfg, replay=True, wall_clock=lambda: NOW_UNIX)
    old = Sender(key=KEY, sign_timestamp=1000)
    assert _feed(dec, old.angular_acceleration(1_000_000)) == 1


def test_verifier_rejects_keys_of_the_wrong_size() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        SignatureVerifier(b"short")


# -- key configuration ------------------------------------------------------------------------------------


def test_key_from_hex_file_raw_file_and_passphrase(tmp_path: Path) -> None:
    assert SigningConfig(key_hex=KEY.hex()).secret_key() == KEY
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    assert SigningConfig(key_file=str(raw)).secret_key() == KEY
    text = tmp_path / "hex.key"
    text.write_text(KEY.hex().upper() + "\n")
    assert SigningConfig(key_file=str(text)).secret_key() == KEY
    assert SigningConfig(passphrase="correct horse").secret_key() == hashlib.sha256(b"correct horse").digest()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({}, "exactly one"),
        ({"key_hex": KEY.hex(), "passphrase": "x"}, "exactly one"),
        ({"key_hex": "zz" * 32}, "not hexadecimal"),
        ({"key_hex": "00" * 31}, "31 bytes"),
        ({"key_hex": KEY.hex(), "link_id": 256}, "link_id"),
        ({"key_hex": KEY.hex(), "accept_unsigned": ("NO_SUCH_MESSAGE",)}, "NO_SUCH_MESSAGE"),
        ({"key_hex": KEY.hex(), "max_future_s": 0.0}, "max_future_s"),
    ],
)
def test_bad_signing_configuration_is_refused_at_start_up(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SigningConfig(**kwargs)  # type: ignore[arg-type]


def test_unreadable_key_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="cannot read key_file"):
        SigningConfig(key_file=str(tmp_path / "missing.key")).secret_key()


def test_unsigned_messages_in_the_accept_list_do_not_steer_the_signed_senders_sequence() -> None:
    dec = _decoder(accept_unsigned=("RADIO_STATUS",))
    genuine = Sender(1, 1, key=KEY, sign_timestamp=NOW_TICKS)
    attacker = Sender(1, 1)  # no key: unsigned, with the autopilot's ids
    samples = 0
    for k in range(200):
        samples += _feed(dec, genuine.angular_acceleration(1_000_000 + 1000 * k), 1.0 + 0.001 * k)
        if k >= 100:  # one spoofed frame per genuine one, its seq 100 ahead of the genuine counter
            attacker.mav.seq = (genuine.mav.seq + 100) % 256
            _feed(dec, attacker.send("radio_status", 0, 0, 0, 0, 0, 0, 0), 1.0 + 0.001 * k)
    assert samples == 200
    assert dec.rejected.total == 0
    assert dec.health()["senders"]["1/1"]["gaps"] == 0
    assert dec.ignored_types["RADIO_STATUS"] == 100  # still accepted as the configuration says


def test_unsigned_time_messages_in_the_accept_list_do_not_move_the_signed_senders_clock() -> None:
    dec = _decoder(accept_unsigned=("SYSTEM_TIME", "TIMESYNC"))
    genuine = Sender(1, 1, key=KEY, sign_timestamp=NOW_TICKS)
    attacker = Sender(1, 1)
    assert _feed(dec, genuine.angular_acceleration(5_000_000), 10.0) == 1  # boot offset 10 - 5 = 5 s
    _feed(dec, attacker.send("system_time", 1_600_000_000_000_000, 900_000), 10.01)  # would say 9.11 s
    _feed(dec, attacker.send("timesync", 0, 9_000_000_000), 10.02)  # a request "sent" at 9 s: offset 1.02 s
    boot = dec.health()["clocks"]["1/1"]["boot"]
    assert boot["offset_s"] == pytest.approx(5.0) and boot["observations"] == 1
    assert dec.health()["clocks"]["1/1"]["unix"]["observations"] == 0
    assert dec.ignored.snapshot() == {"unsigned_time": 2}


def test_an_unsigned_sensor_message_in_the_accept_list_is_timed_by_an_offset_of_its_own() -> None:
    dec = _decoder(accept_unsigned=("ANGULAR_ACCELERATION",))
    genuine = Sender(1, 1, key=KEY, sign_timestamp=NOW_TICKS)
    unsigned = Sender(1, 1)
    assert _feed(dec, genuine.angular_acceleration(5_000_000), 10.0) == 1
    assert _feed(dec, unsigned.angular_acceleration(5_001_000), 10.5) == 1  # used, as configured
    clocks = dec.health()["clocks"]
    assert clocks["1/1"]["boot"]["offset_s"] == pytest.approx(5.0) and clocks["1/1"]["boot"]["observations"] == 1
    assert clocks["1/1 unsigned"]["boot"]["offset_s"] == pytest.approx(5.499)
