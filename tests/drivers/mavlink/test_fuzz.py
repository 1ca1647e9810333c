"""Byte-level fuzzing of the whole decoder: nothing raises, everything is counted, nothing bad comes out."""

from __future__ import annotations

import math

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from alphanav.drivers.mavlink import AngularAccelConfig, GpsConfig, ImuConfig, MavlinkConfig, MavlinkDecoder, TimeConfig
from alphanav.drivers.mavlink.dialect import MESSAGES
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.mavlink.mavsend import Sender, frame_v2

EVERYTHING = MavlinkConfig(
    imus=(
        ImuConfig(),
        ImuConfig(message="HIL_SENSOR"),
        ImuConfig(message="SCALED_IMU"),
        ImuConfig(message="SCALED_IMU2"),
        ImuConfig(message="SCALED_IMU3"),
        ImuConfig(message="RAW_IMU", accel_scale_mps2_per_count=0.01, gyro_scale_rad_s_per_count=0.001),
    ),
    angular_accels=(AngularAccelConfig(),),
    gps=(
        GpsConfig(pos_std_ne_m=5.0, pos_std_d_m=8.0),
        GpsConfig(message="HIL_GPS"),
        GpsConfig(message="GPS_INPUT"),
        GpsConfig(message="GLOBAL_POSITION_INT", pos_std_ne_m=5.0, pos_std_d_m=8.0),
    ),
    time=TimeConfig(policy="sensor"),
)
DECODED_IDS = sorted(MESSAGES)


def _check_sample(x: Sample) -> None:
    if isinstance(x, SpecificForce):
        assert all(math.isfinite(c) and abs(c) <= 1000.0 for c in x.f_ib_b)
    elif isinstance(x, AngularRate):
        assert all(math.isfinite(c) and abs(c) <= 70.0 for c in x.omega_ib_b)
    elif isinstance(x, AngularAcceleration):
        assert all(math.isfinite(c) and abs(c) <= 1e4 for c in x.alpha_ib_b)
    else:
        assert isinstance(x, GpsFix)
        assert abs(x.lat) <= math.pi / 2 and abs(x.lon) <= math.pi and math.isfinite(x.height)
        assert x.pos_std_ne > 0 and x.pos_std_d > 0
        assert (x.v_eb_n is None) == (x.vel_std is None)
        if x.v_eb_n is not None:
            assert all(math.isfinite(c) for c in x.v_eb_n) and x.vel_std is not None and x.vel_std > 0
    assert math.isfinite(x.time) and math.isfinite(x.time_receive)


def _accounted(dec: MavlinkDecoder, n_bytes: int) -> None:
    h = dec.health()
    assert h["bytes"] == n_bytes
    assert h["messages"] <= h["frames"]


@settings(max_examples=300, deadline=None)
@given(chunks=st.lists(st.binary(max_size=400), max_size=8), stream=st.booleans())
def test_arbitrary_bytes_never_raise(chunks: list[bytes], stream: bool) -> None:
    dec = MavlinkDecoder(EVERYTHING)
    out: list[Sample] = []
    for k, chunk in enumerate(chunks):
        out += dec.feed(chunk, 1.0 + k, final=not stream)
    out += dec.finish(10.0)
    for x in out:
        _check_sample(x)
    _accounted(dec, sum(map(len, chunks)))


@settings(max_examples=500, deadline=None)
@given(
    messages=st.lists(
        st.tuples(st.sampled_from(DECODED_IDS), st.binary(min_size=1, max_size=80), st.integers(0, 255)),
        min_size=1,
        max_size=10,
    )
)
def test_valid_frames_with_arbitrary_payloads_never_raise_and_give_only_sane_samples(
    messages: list[tuple[int, bytes, int]],
) -> None:
    """Correct CRC, any field values (NaN, infinity, extreme integers, any flags, any times)."""
    dec = MavlinkDecoder(EVERYTHING)
    out: list[Sample] = []
    for k, (msgid, payload, seq) in enumerate(messages):
        out += dec.feed(frame_v2(msgid, payload, seq=seq), 1.0 + 0.01 * k, final=True)
    for x in out:
        _check_sample(x)
    h = dec.health()
    refused_by_sequence = h["rejected"].get("duplicate", 0) + h["rejected"].get("out_of_order", 0)
    assert h["frames"] == h["messages"] + refused_by_sequence  # every frame passed on is accounted for


@settings(max_examples=200, deadline=None)
@given(
    noise=st.lists(st.binary(max_size=30), min_size=20, max_size=20),
    cuts=st.lists(st.integers(1, 3000), max_size=15),
)
def test_a_sensor_stream_with_noise_between_messages_decodes_every_message(noise: list[bytes], cuts: list[int]) -> None:
    s = Sender()
    frames = []
    for k in range(20):
        frames.append(s.highres_imu(1_000_000 + 5000 * k) if k % 2 else s.angular_acceleration(1_000_000 + 5000 * k))
    data = b"".join(n + f for n, f in zip(noise, frames, strict=True))
    dec = MavlinkDecoder(EVERYTHING)
    out: list[Sample] = []
    start = 0
    for cut in [*sorted({c for c in cuts if c < len(data)}), len(data)]:
        out += dec.feed(data[start:cut], 1.0 + start * 1e-6, final=False)
        start = cut
    out += dec.finish(2.0)
    assert sum(isinstance(x, AngularAcceleration) for x in out) == 10
    assert sum(isinstance(x, SpecificForce) for x in out) == 10
    assert dec.health()["senders"]["1/1"]["lost"] == 0


_INT_RANGES = {"B": (0, 255), "b": (-128, 127), "H": (0, 65535), "h": (-32768, 32767), "I": (0, 2**32 - 1)}
_INT_RANGES |= {"i": (-(2**31), 2**31 - 1), "Q": (0, 2**64 - 1), "q": (-(2**63), 2**63 - 1)}
_SENSOR_MESSAGES = [
    "HIGHRES_IMU",
    "HIL_SENSOR",
    "SCALED_IMU",
    "RAW_IMU",
    "ANGULAR_ACCELERATION",
    "GPS_RAW_INT",
    "HIL_GPS",
    "GPS_INPUT",
    "GLOBAL_POSITION_INT",
]


@st.composite
def _sensor_payload(draw: st.DrawFn) -> tuple[int, bytes]:
    """A payload of a decoded sensor message with every field drawn from its whole type (instances mostly 0)."""
    name = draw(st.sampled_from(_SENSOR_MESSAGES))
    info = MESSAGES[next(i for i, m in MESSAGES.items() if m.name == name)]
    values: list[object] = []
    for field, code in zip(info.index, info.unpacker.format[1:], strict=True):
        if field in ("id", "gps_id"):
            values.append(draw(st.sampled_from([0, 0, 0, 1])))
        elif code == "f":
            values.append(draw(st.floats(width=32)))
        else:
            lo, hi = _INT_RANGES[code]
            values.append(draw(st.one_of(st.integers(lo, hi), st.sampled_from([lo, hi, 0]))))
    payload = info.unpacker.pack(*values).rstrip(b"\x00") or b"\x00"  # MAVLink 2 truncation
    return info.msgid, payload


@pytest.mark.slow
@settings(max_examples=500, deadline=None)
@given(messages=st.lists(_sensor_payload(), min_size=1, max_size=12))
def test_sensor_messages_with_any_field_values_give_only_sane_samples(messages: list[tuple[int, bytes]]) -> None:
    dec = MavlinkDecoder(EVERYTHING)
    out: list[Sample] = []
    for k, (msgid, payload) in enumerate(messages):
        out += dec.feed(frame_v2(msgid, payload, seq=k), 1.0 + 0.01 * k, final=True)
    for x in out:
        _check_sample(x)
    event("gives samples" if out else "gives no sample")
    assert dec.health()["messages"] == len(messages)
