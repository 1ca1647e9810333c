"""Robust framing: every valid frame survives garbage around it; bad bytes are counted, never raised."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from alphanav.drivers.base import RejectionCounter
from alphanav.drivers.mavlink.dialect import mavlink
from alphanav.drivers.mavlink.framing import Framer
from tests.drivers.mavlink.mavsend import Sender, frame_v2, packed_payload


def _frames(n: int, seed: int = 1) -> list[bytes]:
    rng = np.random.default_rng(seed)
    s = Sender()
    out = []
    for k in range(n):
        t = 1_000_000 + 1000 * k
        choice = rng.integers(4)
        if choice == 0:
            out.append(s.highres_imu(t, acc=tuple(rng.normal(size=3)), gyro=tuple(rng.normal(size=3))))
        elif choice == 1:
            out.append(s.angular_acceleration(t, alpha=tuple(rng.normal(size=3))))
        elif choice == 2:
            out.append(s.gps_raw_int(t, lat=int(rng.integers(-900_000_000, 900_000_000))))
        else:
            out.append(s.heartbeat())
    return out


def _framer(**kw: object) -> tuple[Framer, RejectionCounter]:
    rc = RejectionCounter("test")
    return Framer(rc, **kw), rc  # type: ignore[arg-type]


def _stream(framer: Framer, data: bytes, cuts: list[int]) -> list[bytes]:
    out = []
    start = 0
    for cut in [*sorted(set(cuts)), len(data)]:
        out += [f.raw for f in framer.feed(data[start:cut], 0.0, final=False)]
        start = cut
    out += [f.raw for f in framer.finish(0.0)]
    return out


def test_a_clean_stream_gives_every_frame_with_its_header_fields() -> None:
    frames = _frames(40)
    framer, rc = _framer()
    got = framer.feed(b"".join(frames), 12.5, final=True)
    assert [f.raw for f in got] == frames
    assert rc.total == 0
    assert [f.seq for f in got] == [k % 256 for k in range(40)]
    assert all(f.sysid == 1 and f.compid == 1 and f.time_receive == 12.5 and not f.signed for f in got)
    assert framer.bytes_in == sum(map(len, frames)) and framer.bytes_discarded == 0


def test_a_stray_marker_with_a_long_length_does_not_swallow_the_frames_after_it() -> None:
    frames = _frames(3)
    # 0xFD, length 255, no flags: pymavlink's robust parser drops the next 267 bytes as one bad frame
    noise = bytes([0xFD, 255, 0, 0, 0, 1, 1, 0, 0, 0])
    framer, rc = _framer()
    got = framer.feed(noise + b"".join(frames), 0.0, final=True)
    assert [f.raw for f in got] == frames
    assert rc.snapshot() == {"bad_prefix": 1}


def test_pymavlink_robust_parsing_loses_those_frames() -> None:
    """The reason the driver frames itself: the same bytes through pymavlink's own parser."""
    frames = _frames(3)
    noise = bytes([0xFD, 255, 0, 0, 0, 1, 1, 0, 0, 0])
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    got = parser.parse_buffer(noise + b"".join(frames) + bytes(300)) or []
    assert sum(m.get_type() != "BAD_DATA" for m in got) < len(frames)


def test_in_a_stream_a_frame_after_noise_is_not_held_back_waiting_for_the_noise() -> None:
    frames = _frames(2)
    noise = bytes([0xFD, 200, 0, 0, 0, 1, 1, 0, 0, 0])
    framer, _ = _framer()
    got = framer.feed(noise + frames[0] + frames[1], 0.0, final=False)
    assert [f.raw for f in got] == frames


def test_a_stream_split_at_every_byte_gives_the_same_frames() -> None:
    frames = _frames(6)
    data = b"".join(frames)
    framer, rc = _framer()
    assert _stream(framer, data, list(range(1, len(data)))) == frames
    assert rc.total == 0


def test_an_incomplete_frame_waits_for_the_rest_in_a_stream() -> None:
    frame = _frames(1)[0]
    framer, _ = _framer()
    assert framer.feed(frame[:-3], 0.0, final=False) == []
    assert framer.buffered == len(frame) - 3
    got = framer.feed(frame[-3:], 4.0, final=False)
    assert [f.raw for f in got] == [frame] and got[0].time_receive == 4.0


def test_bad_crc_is_counted_and_the_next_frame_kept() -> None:
    a, b = _frames(2)
    bad = bytearray(a)
    bad[12] ^= 0x40
    framer, rc = _framer()
    assert [f.raw for f in framer.feed(bytes(bad) + b, 0.0, final=True)] == [b]
    assert rc.counts["bad_crc"] == 1


def test_unknown_message_is_counted_once_even_with_markers_in_its_payload() -> None:
    unknown = frame_v2(12345, bytes([0xFD, 0xFE, 7, 0xFD, 9, 9, 9, 9, 9, 9, 9, 9, 0xFE]))
    (known,) = _frames(1)
    framer, rc = _framer()
    assert [f.raw for f in framer.feed(unknown + known, 0.0, final=True)] == [known]
    assert rc.snapshot() == {"unknown_message": 1}


def test_truncated_frame_at_the_end_of_a_datagram() -> None:
    (frame,) = _frames(1)
    framer, rc = _framer()
    assert framer.feed(frame[:-5], 0.0, final=True) == []
    assert rc.snapshot() == {"truncated": 1}


def test_bad_length_payload_longer_than_the_message_defines() -> None:
    payload = packed_payload("HEARTBEAT", type=2) + b"\x01\x02"  # 11 bytes, HEARTBEAT has 9
    framer, rc = _framer()
    assert framer.feed(frame_v2(0, payload), 0.0, final=True) == []
    assert rc.snapshot() == {"bad_length": 1}


def test_empty_mavlink2_payload_is_a_bad_length() -> None:
    framer, rc = _framer()
    assert framer.feed(frame_v2(0, b""), 0.0, final=True) == []
    assert rc.snapshot() == {"bad_length": 1}


def test_mavlink1_refused_unless_configured() -> None:
    s = Sender()
    s.mav.heartbeat_send(2, 12, 0, 0, 4, force_mavlink1=True)
    v1 = s.frames[-1]
    assert v1[0] == 0xFE
    framer, rc = _framer()
    assert framer.feed(v1, 0.0, final=True) == []
    assert rc.snapshot() == {"mavlink1": 1}
    framer, rc = _framer(accept_mavlink1=True)
    (got,) = framer.feed(v1, 0.0, final=True)
    assert got.mavlink1 and got.msgid == 0 and got.payload == v1[6:-2] and rc.total == 0


def test_bytes_that_are_no_frame_are_one_bad_prefix_per_stretch() -> None:
    (frame,) = _frames(1)
    framer, rc = _framer()
    assert [f.raw for f in framer.feed(b"hello" + frame + b"world", 0.0, final=True)] == [frame]
    assert rc.snapshot() == {"bad_prefix": 2}
    assert framer.bytes_discarded == 10


def test_garbage_between_frames_never_loses_a_frame_seeded() -> None:
    rng = np.random.default_rng(7)
    frames = _frames(300, seed=3)
    parts = []
    for f in frames:
        parts.append(rng.integers(0, 256, size=int(rng.integers(0, 30)), dtype=np.uint8).tobytes())
        if rng.random() < 0.3:
            parts.append(bytes([0xFD, int(rng.integers(256)), 0]))
        parts.append(f)
    data = b"".join(parts)
    framer, rc = _framer()
    assert [f.raw for f in framer.feed(data, 0.0, final=True)] == frames
    framer, _ = _framer()
    cuts = sorted(int(c) for c in rng.integers(1, len(data), size=200))
    assert _stream(framer, data, cuts) == frames
    assert rc.total > 0


# -- property tests ----------------------------------------------------------------------------------------

_FRAMES = _frames(64, seed=11)


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=2000), cuts=st.lists(st.integers(0, 2000), max_size=20))
def test_arbitrary_bytes_never_raise_and_every_byte_is_accounted_for(data: bytes, cuts: list[int]) -> None:
    framer, _ = _framer()
    out = framer.feed(data, 0.0, final=True)
    assert framer.bytes_discarded + sum(len(f.raw) for f in out) == len(data)
    framer, _ = _framer()
    frames = _stream(framer, data, [c for c in cuts if c < len(data)])
    assert framer.bytes_discarded + sum(map(len, frames)) == len(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    picks=st.lists(st.integers(0, len(_FRAMES) - 1), min_size=1, max_size=12),
    garbage=st.lists(st.binary(max_size=40), min_size=13, max_size=13),
    cuts=st.lists(st.integers(1, 1200), max_size=10),
)
def test_valid_frames_with_garbage_between_are_all_recovered(
    picks: list[int], garbage: list[bytes], cuts: list[int]
) -> None:
    frames = [_FRAMES[i] for i in picks]
    data = b"".join(g + f for g, f in zip(garbage, frames, strict=False)) + garbage[-1]
    framer, _ = _framer()
    assert [f.raw for f in framer.feed(data, 0.0, final=True)] == frames
    framer, _ = _framer()
    assert _stream(framer, data, [c for c in cuts if c < len(data)]) == frames


@settings(max_examples=300, deadline=None)
@given(
    picks=st.lists(st.integers(0, len(_FRAMES) - 1), min_size=1, max_size=12),
    damage=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 300), st.integers(1, 255)), max_size=6),
)
def test_damaged_frames_are_dropped_and_all_others_recovered(
    picks: list[int], damage: list[tuple[int, int, int]]
) -> None:
    frames = [bytearray(_FRAMES[i]) for i in picks]
    for which, at, flip in damage:
        if which < len(frames):
            frames[which][at % len(frames[which])] ^= flip
    damaged = {k for k, (f, i) in enumerate(zip(frames, picks, strict=True)) if bytes(f) != _FRAMES[i]}
    framer, rc = _framer()
    got = [f.raw for f in framer.feed(b"".join(frames), 0.0, final=True)]
    assert got == [bytes(f) for k, f in enumerate(frames) if k not in damaged]
    assert (rc.total > 0) == bool(damaged)
