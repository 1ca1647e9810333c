"""Reassembly of the library's frames: multi-frame transfers interleaved from several nodes, transfer-id wrap,
toggle bits, the CRC, and frame loss (a lost frame is one counted incomplete transfer, never a wrong sample)."""

from __future__ import annotations

import math
import random

import can
import dronecan
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alphanav.drivers.dronecan import DroneCanConfig, DroneCanDecoder
from alphanav.drivers.dronecan.transfers import crc16
from alphanav.estimator.samples import GpsFix, Sample
from tests.drivers.dronecan.peer import fix2, frames_of, node_status


def _fix(k: int, usec: int) -> object:
    return fix2(
        timestamp_usec=usec,
        latitude_deg_1e8=3_200_000_000 + k,
        longitude_deg_1e8=3_480_000_000 - k,
        height_ellipsoid_mm=1000 + k,
        ned_velocity=[0.5, -0.25, 0.125],
        status=3,
        sats_used=10,
        covariance=[1.0, 1.0, 4.0, 0.25, 0.25, 0.25],
    )


def _lat_1e8(s: Sample) -> int:
    assert isinstance(s, GpsFix)
    return round(math.degrees(s.lat) * 1e8)


def _decoder(**kw: object) -> DroneCanDecoder:
    return DroneCanDecoder(DroneCanConfig(source="t", time_policy="receive", **kw))  # type: ignore[arg-type]


def _feed(dec: DroneCanDecoder, frames: list[tuple[can.Message, float]]) -> list[Sample]:
    out: list[Sample] = []
    for msg, t in frames:
        dec.feed(msg, t, out)
    return out


def _accounted(dec: DroneCanDecoder) -> None:
    assert dec.frames == dec.frames_consumed + dec.frames_discarded + dec.frames_ignored + dec.frames_pending


@pytest.mark.parametrize("data", [b"", b"\x01", bytes(range(200))])
def test_crc_is_the_library_crc(data: bytes) -> None:
    for seed in (0xFFFF, 0x1234, 0):
        assert crc16(data, seed) == dronecan.dsdl.common.crc16_from_bytes(data, initial=seed)


def test_interleaved_nodes_and_transfer_id_wrap() -> None:
    """Three nodes' Fix2 transfers (10 frames each) interleaved frame by frame, 40 each: ids wrap at 32."""
    streams = {
        node: [f for k in range(40) for f in frames_of(_fix(k, 0), node_id=node, transfer_id=k)] for node in (5, 6, 7)
    }
    assert len(streams[5]) == 400  # 10 frames per Fix2
    interleaved = [(f, 0.001 * i) for i, fs in enumerate(zip(*streams.values(), strict=True)) for f in fs]
    # every node is a GPS of its own decoder: node-id filters keep each stream apart
    for node in (5, 6, 7):
        dec = DroneCanDecoder(DroneCanConfig(source="t", time_policy="receive", nodes=(node,)))
        got = _feed(dec, interleaved)
        assert [_lat_1e8(s) for s in got] == [3_200_000_000 + k for k in range(40)]
        assert [s.seq for s in got] == list(range(1, 41))
        assert dec.rejections.total == 0
        assert dec.frames_ignored == 800  # the other two nodes, filtered
        _accounted(dec)


def test_second_node_on_one_input_is_rejected_not_mixed() -> None:
    a = [(f, 0.0) for f in frames_of(_fix(1, 0), node_id=5, transfer_id=0)]
    b = [(f, 0.1) for f in frames_of(_fix(2, 0), node_id=6, transfer_id=0)]
    dec = _decoder()
    got = _feed(dec, a + b)
    assert len(got) == 1
    assert dec.rejections.counts == {"other_node": 1}
    assert dec.health()["inputs"]["gps"]["other_nodes"] == [6]  # type: ignore[index]
    _accounted(dec)


@pytest.mark.parametrize("lost", [[0], [3], [9], [4, 5], [1, 2, 3], [8, 9]])
def test_lost_frames_make_one_incomplete_transfer(lost: list[int]) -> None:
    """Transfer 1 of three loses frames; transfers 0 and 2 come through, nothing wrong is decoded."""
    frames = [frames_of(_fix(k, 0), node_id=9, transfer_id=k) for k in range(3)]
    kept = [f for i, f in enumerate(frames[1]) if i not in lost]
    stream = [(f, 0.001 * i) for i, f in enumerate(frames[0] + kept + frames[2])]
    dec = _decoder()
    got = _feed(dec, stream)
    dec.flush()
    assert [_lat_1e8(s) for s in got] == [3_200_000_000, 3_200_000_002]
    assert dec.rejections.total >= 1
    bad = set(dec.rejections.counts)
    assert bad <= {"incomplete_transfer", "orphan_frame", "crc_mismatch"}
    if 0 not in lost:  # the start was seen: the whole transfer is one rejection
        assert dec.rejections.counts["incomplete_transfer"] + dec.rejections.counts["crc_mismatch"] == 1
    assert dec.frames_discarded == 10 - len(lost)
    _accounted(dec)


def test_duplicate_and_old_transfers() -> None:
    one = frames_of(_fix(1, 0), node_id=9, transfer_id=3)
    two = frames_of(_fix(2, 0), node_id=9, transfer_id=4)
    dec = _decoder()
    got = _feed(dec, [(f, 0.0) for f in one + two + one + two])
    assert len(got) == 2
    assert dec.rejections.counts == {"duplicate_transfer": 1, "out_of_order": 1}
    _accounted(dec)


def test_silent_transfer_times_out() -> None:
    frames = frames_of(_fix(1, 0), node_id=9, transfer_id=0)[:4]
    status = frames_of(node_status(uptime_sec=1), node_id=3, transfer_id=0)
    dec = _decoder(transfer_timeout_s=0.5)
    _feed(dec, [(f, 0.0) for f in frames] + [(status[0], 2.0)])
    assert dec.rejections.counts == {"incomplete_transfer": 1}
    assert dec.frames_pending == 0
    _accounted(dec)


def test_shuffled_frames_never_make_a_wrong_sample() -> None:
    """Frames of 30 transfers from 3 nodes with random loss, duplication and swaps: every sample is one sent."""
    rng = random.Random(3)
    sent = {}
    frames: list[can.Message] = []
    for k in range(30):
        node = 5 + k % 3
        msg = _fix(k, 0)
        sent[3_200_000_000 + k] = node
        frames += frames_of(msg, node_id=node, transfer_id=k // 3)
    mangled: list[can.Message] = []
    for f in frames:
        r = rng.random()
        if r < 0.03:
            continue
        mangled.append(f)
        if r > 0.97:
            mangled.append(f)
    for _ in range(10):
        i = rng.randrange(len(mangled) - 1)
        mangled[i], mangled[i + 1] = mangled[i + 1], mangled[i]
    for node in (5, 6, 7):
        dec = DroneCanDecoder(DroneCanConfig(source="t", time_policy="receive", nodes=(node,)))
        got = _feed(dec, [(f, 0.001 * i) for i, f in enumerate(mangled)])
        dec.flush()
        for s in got:
            assert isinstance(s, GpsFix)
            key = _lat_1e8(s)
            assert sent[key] == node
        _accounted(dec)


_IDS = st.one_of(
    st.integers(0, 0x1FFFFFFF),
    st.builds(
        lambda d, n, p: (p << 24) | (d << 8) | n,
        st.sampled_from([1063, 1003, 341, 20170, 7]),
        st.integers(0, 127),
        st.integers(0, 31),
    ),
)
_FRAME = st.builds(
    lambda i, data, ext, rtr, err, fd: can.Message(
        arbitration_id=i if ext else i & 0x7FF,
        data=data if fd else data[:8],
        is_extended_id=ext,
        is_remote_frame=rtr,
        is_error_frame=err,
        is_fd=fd,
    ),
    _IDS,
    st.binary(max_size=64),
    st.booleans(),
    st.booleans(),
    st.booleans(),
    st.booleans(),  # CAN FD frames (up to 64 bytes) too
)


@settings(max_examples=300, deadline=None)
@given(frames=st.lists(_FRAME, max_size=60), real=st.lists(st.integers(0, 40), max_size=6))
def test_fuzz_raw_frames_every_frame_accounted(frames: list[can.Message], real: list[int]) -> None:
    """Arbitrary frames, mixed with real transfers: no exception, every frame in exactly one count."""
    for k in real:
        frames = frames[:k] + frames_of(_fix(k, 1000 + k), node_id=1 + k % 3, transfer_id=k) + frames[k:]
    dec = _decoder()
    out = _feed(dec, [(f, 0.001 * i) for i, f in enumerate(frames)])
    _accounted(dec)
    assert "internal_error" not in dec.rejections.counts
    dec.flush()
    assert dec.frames_pending == 0
    _accounted(dec)
    assert len(out) <= len(real)  # only the real transfers can make samples
    assert dec.frames_consumed >= sum(1 for s in out) * 10
