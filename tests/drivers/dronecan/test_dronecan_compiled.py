"""The precompiled payload decoders against the ``dronecan`` library's own decoder: the same values (or the same
exception type) for real messages, for random payloads and for payloads cut short or padded."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alphanav.drivers.dronecan import message_type
from alphanav.drivers.dronecan.types import ANGULAR_ACCELERATION, FIX2, NODE_STATUS, RAW_IMU
from tests.drivers.dronecan.peer import fix2, frames_of, node_status, raw_imu, triad

NAMES = (FIX2, RAW_IMU, NODE_STATUS, ANGULAR_ACCELERATION, "uavcan.equipment.gnss.Auxiliary",
         "uavcan.equipment.ahrs.Solution", "uavcan.protocol.debug.LogMessage")  # fmt: skip


def _plain(value: Any, dtype: Any) -> Any:
    """A library or compiled value as plain Python: dicts, lists, numbers (NaN as a string, for ==)."""
    from dronecan.dsdl import ArrayType, CompoundType, PrimitiveType

    if isinstance(dtype, CompoundType):
        return {f.name: _plain(getattr(value, f.name), f.type) for f in dtype.fields if f.name}
    if isinstance(dtype, ArrayType):
        return [_plain(v, dtype.value_type) for v in value]
    assert isinstance(dtype, PrimitiveType)
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


def _both(name: str, payload: bytes, *, fd: bool = False) -> tuple[Any, Any]:
    """The library's and the compiled decode (``fd``: without tail array optimization, as a CAN FD transfer)."""
    t = message_type(name)
    results = []
    library = (lambda p: t.decode_library(p, tao=False)) if fd else t.decode_library
    for decode in (library, t.decode_fd if fd else t.decode):
        try:
            results.append(_plain(decode(payload), t.dtype))
        except (ValueError, IndexError) as exc:
            results.append(type(exc))
    return results[0], results[1]


def _payload(msg: Any) -> bytes:
    import dronecan

    return bytes(dronecan.transport.Transfer(payload=msg, source_node_id=1).payload)


@pytest.mark.parametrize(
    "msg",
    [
        fix2(timestamp_usec=123, latitude_deg_1e8=-3_212_345_678, longitude_deg_1e8=17_999_999_999,
             height_ellipsoid_mm=-12_345, height_msl_mm=67_108_863, ned_velocity=[1.5, -2.25, 1e30], status=3,
             mode=2, sub_mode=1, sats_used=63, covariance=[1.0, -2.0, 65504.0, 1e-7, float("nan"), 0.5], pdop=1.5),
        fix2(covariance=[]),
        raw_imu(timestamp_usec=2**56 - 1, integration_interval=0.0025, rate_gyro_latest=[0.1, -0.2, 3e-6],
                accelerometer_integral=[1.0, 2.0, -3.0], covariance=[0.5] * 36),
        raw_imu(),
        node_status(uptime_sec=2**32 - 1, health=3, mode=7, sub_mode=5, vendor_specific_status_code=65535),
        triad(timestamp_usec=1, sensor_id=255, angular_acceleration=[-1e-3, 7.0, float("inf")], covariance=[1.0] * 9),
    ],
)  # fmt: skip
def test_messages_decode_alike(msg: Any) -> None:
    name = msg._type.full_name
    lib, compiled = _both(name, _payload(msg))
    assert lib == compiled
    assert isinstance(lib, dict)
    import dronecan

    fd_payload = bytes(dronecan.transport.Transfer(payload=msg, source_node_id=1, canfd=True).payload)  # no TAO
    lib_fd, compiled_fd = _both(name, fd_payload, fd=True)
    assert lib_fd == compiled_fd == lib
    assert len(frames_of(msg, node_id=1, transfer_id=0)) >= 1


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(NAMES), payload=st.binary(max_size=120))
def test_random_payloads_decode_alike(name: str, payload: bytes) -> None:
    lib, compiled = _both(name, payload)
    assert lib == compiled
    lib_fd, compiled_fd = _both(name, payload, fd=True)
    assert lib_fd == compiled_fd


@settings(max_examples=100, deadline=None)
@given(cut=st.integers(0, 60), pad=st.binary(max_size=8))
def test_cut_and_padded_fix2_decode_alike(cut: int, pad: bytes) -> None:
    p = _payload(fix2(latitude_deg_1e8=5, covariance=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], status=3))
    for payload in (p[:cut], p + pad):
        lib, compiled = _both(FIX2, payload)
        assert lib == compiled
