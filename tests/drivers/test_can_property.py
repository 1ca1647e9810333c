"""Property: arbitrary frames never raise, and every frame ends in a valid sample or a counted rejection."""

from __future__ import annotations

import itertools
import math

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from alphanav.drivers.can import ALPHANAV_FD_SIGNALS, ALPHANAV_SIGNALS, CanConfig, CanDecoder
from alphanav.drivers.can.reasons import NON_DISCARDING
from alphanav.estimator.samples import GpsFix, Sample, is_finite_vector
from tests.drivers.can_frames import DB, gps_fix, imu_epoch, imu_epoch_fd

MAPPED = [(m.frame_id, m.length) for m in DB.messages]


@st.composite
def arbitrary_frame(draw: st.DrawFn) -> can.Message:
    """Any identifier, flags and payload, biased towards mapped identifiers so the deep checks run too."""
    extended = draw(st.booleans())
    if draw(st.booleans()):
        frame_id, length = draw(st.sampled_from(MAPPED))
        if draw(st.integers(0, 4)) == 0:
            length = draw(st.integers(0, 64))
    else:
        frame_id = draw(st.integers(0, 0x1FFFFFFF if extended else 0x7FF))
        length = draw(st.integers(0, 64))
    return can.Message(
        arbitration_id=frame_id,
        is_extended_id=extended if draw(st.integers(0, 3)) == 0 else False,
        is_remote_frame=draw(st.integers(0, 9)) == 0,
        is_error_frame=draw(st.integers(0, 9)) == 0,
        is_fd=draw(st.integers(0, 5)) == 0,
        data=draw(st.binary(min_size=length, max_size=length)),
        check=False,
    )


@st.composite
def valid_epoch_frames(draw: st.DrawFn) -> list[can.Message]:
    """Whole epochs with drawn counters and times, so that samples come out between the garbage."""
    counter = draw(st.integers(0, 255))
    t_us = draw(st.integers(0, 2**32 - 1))
    kind = draw(st.integers(0, 2))
    if kind == 0:
        return imu_epoch(counter, t_us)
    if kind == 1:
        return [imu_epoch_fd(counter, t_us, status=draw(st.sampled_from([(0, 0, 0), (0, 1, 0)])))]
    return gps_fix(counter, t_us, fix_type=draw(st.integers(0, 6)))


streams = st.lists(st.one_of(arbitrary_frame().map(lambda m: [m]), valid_epoch_frames()), max_size=60).map(
    lambda chunks: [m for chunk in chunks for m in chunk]
)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=streams, socketcan_errors=st.booleans(), fd=st.booleans())
def test_arbitrary_frames_never_raise_and_all_are_accounted_for(
    frames: list[can.Message], socketcan_errors: bool, fd: bool
) -> None:
    signals = ALPHANAV_FD_SIGNALS if fd else ALPHANAV_SIGNALS
    dec = CanDecoder(CanConfig(source="p", signals=signals), decode_error_frames=socketcan_errors)
    out: list[Sample] = []
    for k, m in enumerate(frames):
        dec.feed(m, 0.001 * k, out)
    dec.flush()
    counts = dec.rejections.snapshot()
    assert "internal_error" not in counts, dec.rejections.last_detail
    # every frame part is in exactly one sample (a triad: 2 classic frames or 1 FD frame; a fix: 5 frames) or
    # discarded by a counted rejection; an FD frame is a part of each of the three triads
    used = sum(5 if isinstance(s, GpsFix) else 1 if fd else 2 for s in out)
    assert dec.parts_pending == 0
    assert dec.parts_received == used + dec.parts_discarded
    routed_fd = sum(1 for m in frames if m.arbitration_id == 0x110 and not (m.is_error_frame or m.is_remote_frame)
                    and not m.is_extended_id)  # fmt: skip
    assert dec.parts_received == len(frames) + (2 * routed_fd if fd else 0)
    discarding = sum(n for reason, n in counts.items() if reason not in NON_DISCARDING)
    assert discarding <= dec.parts_discarded
    assert (discarding == 0) == (dec.parts_discarded == 0)
    for s in out:
        if isinstance(s, GpsFix):
            assert math.isfinite(s.lat) and abs(s.lat) <= math.pi / 2 and s.fix_type >= 3
            assert s.pos_std_ne > 0 and s.pos_std_d > 0
        else:
            assert is_finite_vector(
                s.alpha_ib_b if hasattr(s, "alpha_ib_b") else getattr(s, "f_ib_b", None) or s.omega_ib_b
            )  # type: ignore[union-attr]
        assert s.time_sensor is not None and math.isfinite(s.time)
    # samples of one kind come out in strictly increasing sensor time and sequence
    for kind in {type(s) for s in out}:
        series = [s for s in out if type(s) is kind]
        assert all(a.seq < b.seq and a.time < b.time for a, b in itertools.pairwise(series))
