"""Datagrams of ignored message ids skip the CRC (issue 18) and are counted exactly as before."""

from __future__ import annotations

from typing import Any

from alphanav.drivers.mavlink import GpsConfig, MavlinkConfig, MavlinkDecoder, SigningConfig
from alphanav.drivers.mavlink.dialect import message_id
from alphanav.tools.bench.mavlink_parse import hil_stream
from tests.drivers.mavlink.mavsend import KEY

#: MAVLink for GPS only (the IMU on CAN): the HIL stream's HIGHRES_IMU and ANGULAR_ACCELERATION are ignored.
GPS_ONLY = MavlinkConfig(name="gps", imus=(), angular_accels=(), gps=(GpsConfig(),))


def _flip(frame: bytes) -> bytes:
    """One payload bit flipped: the CRC no longer matches."""
    return frame[:12] + bytes([frame[12] ^ 1]) + frame[13:]


def _run(dec: MavlinkDecoder, datagrams: list[bytes], *, final: bool = True) -> dict[str, Any]:
    samples = []
    for k, d in enumerate(datagrams):
        samples += dec.feed(d, 100.0 + 5e-4 * k, final=final)
    samples += dec.finish(200.0)
    return {
        "samples": samples,
        "ignored": dec.ignored.snapshot(),
        "ignored_details": dict(dec.ignored.last_detail),
        "ignored_messages": dict(dec.ignored_types),
        "rejected": dec.rejected.snapshot(),
        "events": dict(dec.events),
        "accepted": dec.messages_accepted,
        "framer": (dec.framer.bytes_in, dec.framer.frames_out, dec.framer.bytes_discarded),
    }


def test_ignored_ids_are_those_the_configuration_does_not_use() -> None:
    ids = MavlinkDecoder(GPS_ONLY).unchecked_ids
    assert message_id("HIGHRES_IMU") in ids and message_id("HEARTBEAT") in ids
    assert message_id("GPS_RAW_INT") not in ids  # the configured GPS
    assert message_id("SYSTEM_TIME") not in ids and message_id("TIMESYNC") not in ids  # clock synchronisation
    assert MavlinkDecoder(GPS_ONLY, check_ignored_crc=True).unchecked_ids == frozenset()


def test_counts_and_samples_are_those_of_the_checked_path() -> None:
    stream = hil_stream(3000)
    stream[1000:1000] = [stream[999]]  # a duplicate of an ignored message: refused by its sequence as before
    del stream[2000]  # a gap in the sender's sequence
    fast = _run(MavlinkDecoder(GPS_ONLY), stream)
    checked = _run(MavlinkDecoder(GPS_ONLY, check_ignored_crc=True), stream)
    assert fast == checked
    assert fast["ignored_messages"]["HIGHRES_IMU"] > 1000 and len(fast["samples"]) == 15  # GPS every 100th epoch
    assert fast["rejected"] == {"duplicate": 1} and fast["events"] == {"sequence_gap": 1}


def test_a_corrupted_ignored_datagram_counts_as_ignored_and_a_used_one_as_bad_crc() -> None:
    stream = hil_stream(400)
    imu = next(i for i, d in enumerate(stream) if d[7] == message_id("HIGHRES_IMU"))
    gps = next(i for i, d in enumerate(stream) if d[7] == message_id("GPS_RAW_INT"))
    damaged = list(stream)
    damaged[imu], damaged[gps] = _flip(stream[imu]), _flip(stream[gps])
    fast = _run(MavlinkDecoder(GPS_ONLY), damaged)
    checked = _run(MavlinkDecoder(GPS_ONLY, check_ignored_crc=True), damaged)
    assert fast["rejected"] == {"bad_crc": 1}  # the GPS fix: checked as always
    assert checked["rejected"] == {"bad_crc": 2}
    assert fast["ignored"]["unsupported_message"] == checked["ignored"]["unsupported_message"] + 1


def test_streams_and_signed_links_check_every_crc() -> None:
    stream = hil_stream(400)
    imu = next(i for i, d in enumerate(stream) if d[7] == message_id("HIGHRES_IMU"))
    damaged = list(stream)
    damaged[imu] = _flip(stream[imu])
    as_stream = _run(MavlinkDecoder(GPS_ONLY), [b"".join(damaged)], final=False)
    assert as_stream["rejected"] == {"bad_crc": 1}  # a frame in a stream is never skipped unverified
    signed = MavlinkConfig(
        name="gps", imus=(), angular_accels=(), gps=(GpsConfig(),), signing=SigningConfig(key_hex=KEY.hex())
    )
    assert MavlinkDecoder(signed).unchecked_ids == frozenset()
