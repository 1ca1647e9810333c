"""ACCEL_ARRAY (the project dialect's accelerometer-array message, GFINS, issue 15): one epoch becomes one
AccelArraySample in the configured order; flags, a count that is not the configured array's, non-finite and
out-of-range values are counted refusals."""

from __future__ import annotations

import math
import struct

import pytest

from alphanav.drivers.mavlink import AccelArrayConfig, MavlinkConfig, MavlinkDecoder
from alphanav.drivers.mavlink.dialect import MESSAGES, mavlink, message_id
from alphanav.estimator.samples import AccelArraySample, Sample
from tests.drivers.mavlink.mavsend import Sender

F6 = [0.5, -9.80665, 1.25, 3.0, -167.0, 1e-5]


def f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def _frame(f_k: list[float], *, count: int | None = None, flags: int = 0, t_us: int = 2_000_000, id_: int = 0) -> bytes:
    return Sender().send(
        "accel_array", t_us, f_k + [0.0] * (16 - len(f_k)), len(f_k) if count is None else count, id_, flags
    )


def _decode(cfg: MavlinkConfig, *frames: bytes) -> tuple[list[Sample], MavlinkDecoder]:
    dec = MavlinkDecoder(cfg)
    out: list[Sample] = []
    for k, frame in enumerate(frames):
        out += dec.feed(frame, 100.0 + 0.001 * k, final=True)
    return out, dec


def _cfg(**kw: object) -> MavlinkConfig:
    return MavlinkConfig(imus=(), angular_accels=(), gps=(), accel_arrays=(AccelArrayConfig(**kw),))  # type: ignore[arg-type]


def test_the_message_is_in_the_dialect_and_indexed() -> None:
    info = MESSAGES[message_id("ACCEL_ARRAY")]
    assert info.msgid == 52601 and info.index == {"time_usec": 0, "f": 1, "count": 17, "id": 18, "flags": 19}
    assert MavlinkConfig().accel_arrays == ()  # no array read unless configured


def test_an_epoch_gives_one_sample_in_order_as_float32() -> None:
    out, dec = _decode(_cfg(channels=6, source="arr"), _frame(F6))
    (s,) = out
    assert isinstance(s, AccelArraySample)
    assert s.f_k == tuple(f32(x) for x in F6)
    assert s.time_sensor == 2.0 and s.source == "arr"
    assert dec.samples == {"accel_array": 1}


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (_frame(F6, flags=mavlink.ACCEL_ARRAY_FLAGS_FAULT), "sensor_fault"),
        (_frame(F6, flags=mavlink.ACCEL_ARRAY_FLAGS_OVERRANGE), "sensor_overrange"),
        (_frame(F6, flags=0x40), "sensor_flags"),
        (_frame([*F6, 0.0]), "array_size"),
        (_frame([*F6[:5], math.nan]), "not_finite"),
        (_frame([*F6[:5], 2500.0]), "out_of_range"),
    ],
)
def test_bad_epochs_are_counted_refusals(frame: bytes, reason: str) -> None:
    out, dec = _decode(_cfg(channels=6), frame)
    assert out == [] and dec.rejected.snapshot() == {reason: 1}


def test_entries_beyond_count_are_ignored_and_other_instances_are_not_read() -> None:
    f = [*F6, *([math.nan] * 10)]  # beyond count: not looked at
    frame = Sender().send("accel_array", 1_000_000, f, 6, 0, 0)
    out, _ = _decode(_cfg(channels=6), frame)
    assert len(out) == 1
    out, dec = _decode(_cfg(channels=6), _frame(F6, id_=3))
    assert out == [] and dec.ignored.snapshot() == {"unconfigured_instance": 1}
