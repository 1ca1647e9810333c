"""The precompiled extraction equals cantools' decode for every message, and checks the declared ranges."""

from __future__ import annotations

import math
from pathlib import Path

import cantools.database.can as cdb
import numpy as np
import pytest

from alphanav.drivers.can.codec import compile_message, explain
from alphanav.drivers.can.config import DEFAULT_DBC
from alphanav.drivers.can.decoder import load_dbc

USER_DBC = Path(__file__).with_name("data") / "user_motorola.dbc"


def _payloads(message: cdb.Message, rng: np.random.Generator, n: int) -> list[bytes]:
    """Random payloads plus the edge patterns (all zeros, all ones, alternating bits)."""
    L = message.length
    fixed = [bytes(L), b"\xff" * L, b"\x55" * L, b"\xaa" * L, bytes(range(L)), bytes(range(255, 255 - L, -1))]
    return fixed + [rng.bytes(L) for _ in range(n)]


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return a == b and type(a) is type(b)


@pytest.mark.parametrize("dbc", [DEFAULT_DBC, USER_DBC], ids=["alphanav", "user_motorola_float_fd"])
def test_extraction_equals_cantools_decode_for_every_message(dbc: Path) -> None:
    db = load_dbc(dbc)
    rng = np.random.default_rng(5)
    for message in db.messages:
        codec = compile_message(message)
        names = [s.name for s in codec.layouts]
        for data in _payloads(message, rng, 500):
            expected = message.decode(data, decode_choices=False)
            got = dict(zip(names, codec.physical(codec.extract_unchecked(data)), strict=True))
            assert expected.keys() == got.keys()
            bad = {k: (expected[k], got[k]) for k in expected if not _same(expected[k], got[k])}
            assert not bad, f"{message.name}: {bad} for {data.hex()}"


def test_the_user_dbc_exercises_what_the_codec_claims() -> None:
    """Motorola signals across byte boundaries, offsets, floats, an FD frame and extended ids are all present."""
    db = load_dbc(USER_DBC)
    signals = [s for m in db.messages for s in m.signals]
    assert any(s.byte_order == "big_endian" and s.start % 8 != 7 for s in signals)
    assert any(s.offset != 0 for s in signals)
    assert any(s.is_float for s in signals)
    assert any(m.is_fd and m.length > 8 for m in db.messages)
    assert any(m.is_extended_frame for m in db.messages)


def test_checked_extraction_rejects_values_outside_the_declared_range() -> None:
    db = load_dbc(DEFAULT_DBC)
    gps_lat = compile_message(db.get_message_by_name("GPS_LAT"))
    at_limit = db.encode_message("GPS_LAT", {"Counter": 1, "Latitude": 90.0, "HorizAcc": 1.0})
    assert gps_lat.extract(at_limit) is not None  # 90 deg itself is in range, despite 1e-7 not being exact
    raw = int(90.0 / 1e-7) + 1
    beyond = bytearray(at_limit)
    beyond[1:5] = raw.to_bytes(4, "little", signed=True)
    assert gps_lat.extract(bytes(beyond)) is None
    reason, detail = explain(gps_lat.layouts, gps_lat.extract_unchecked(bytes(beyond)))
    assert reason == "out_of_range"
    assert detail.startswith("Latitude = 90.0000001")


def test_float_signals_that_are_not_finite_are_reported_as_such() -> None:
    db = load_dbc(USER_DBC)
    msg = db.get_message_by_name("IMU_ACC")
    codec = compile_message(msg)
    data = bytearray(msg.encode({"Seq": 1, "Health": 0, "TimeMs": 10, "AccX": 1.0, "AccY": 2.0, "AccZ": -9.5}))
    assert codec.extract(bytes(data)) is not None
    for bad in (float("nan"), float("inf"), -float("inf")):
        data[4:8] = np.float32(bad).tobytes()
        assert codec.extract(bytes(data)) is None
        assert explain(codec.layouts, codec.extract_unchecked(bytes(data)))[0] == "not_finite"
    data[4:8] = np.float32(250.0).tobytes()  # finite, beyond the declared 200
    assert explain(codec.layouts, codec.extract_unchecked(bytes(data)))[0] == "out_of_range"


def test_full_range_signals_get_no_check_at_all() -> None:
    """A declared range that every raw value satisfies costs nothing on the hot path."""
    db = load_dbc(DEFAULT_DBC)
    codec = compile_message(db.get_message_by_name("ANG_ACCEL_XY"))
    assert all(s.raw_lo is None and s.raw_hi is None for s in codec.layouts)
    fix = compile_message(db.get_message_by_name("GPS_TIME"))
    assert [(s.name, s.raw_lo, s.raw_hi) for s in fix.layouts if s.raw_hi is not None] == [("FixType", None, 6)]


def test_multiplexed_messages_are_refused_clearly() -> None:
    db = cdb.Database()
    db.add_dbc_string(
        'VERSION ""\nBS_:\nBU_: A\nBO_ 100 MUX: 8 A\n SG_ Sel M : 0|8@1+ (1,0) [0|255] "" A\n'
        ' SG_ V0 m0 : 8|16@1+ (1,0) [0|65535] "" A\n SG_ V1 m1 : 8|16@1+ (1,0) [0|65535] "" A\n'
    )
    with pytest.raises(ValueError, match="MUX is multiplexed"):
        compile_message(db.get_message_by_name("MUX"))
