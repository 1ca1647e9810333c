"""The accelerometer-array layout of alphanav.dbc (GFINS, issue 15): epochs decoded to AccelArraySample, each bad
frame a counted rejection with the triads' reasons, a user's DBC mapping its own array channels."""

from __future__ import annotations

import math
from pathlib import Path

import can
import cantools
import pytest

from alphanav.drivers.can import ArrayMap, CanConfig, CanDecoder, SignalMap, SignalRef, alphanav_array_map
from alphanav.estimator.samples import AccelArraySample, Sample
from tests.drivers.can_frames import DB, frame


def _decoder(n: int = 6, **kwargs: object) -> CanDecoder:
    return CanDecoder(CanConfig(source="arr", signals=SignalMap(), array_channels=n, **kwargs))  # type: ignore[arg-type]


def _epoch(
    counter: int, time_us: int, f_k: list[float], *, status: int = 0, version: int = 1, skip: int = -1
) -> list[can.Message]:
    """ACCEL_ARRAY_HDR and the channel frames of one epoch (channel frame ``skip`` left out)."""
    hdr = {"Counter": counter, "TimeStamp": time_us, "Status": status, "LayoutVersion": version}
    msg = DB.get_message_by_name("ACCEL_ARRAY_HDR")
    out = [can.Message(arbitration_id=msg.frame_id, is_extended_id=False, data=msg.encode(hdr, strict=False))]
    for j in range((len(f_k) + 1) // 2):
        if j == skip:
            continue
        a, b = 2 * j, 2 * j + 1
        values = {
            "Counter": counter,
            f"AccelCh{a + 1:02d}": f_k[a],
            f"AccelCh{b + 1:02d}": f_k[b] if b < len(f_k) else 0,
        }
        out.append(frame(f"ACCEL_ARRAY_{a + 1:02d}_{b + 1:02d}", values))
    return out


def _feed(dec: CanDecoder, frames: list[can.Message], t_rx: float) -> list[Sample]:
    out: list[Sample] = []
    for m in frames:
        dec.feed(m, t_rx, out)
    return out


F6 = [0.5, -9.80665, 1.25, 3.0, -167.0, 0.00002]


def test_the_shipped_layout_is_version_1_of_alphanav_1_2_with_its_stated_ranges_and_resolution() -> None:
    assert DB.version == "alphanav-1.2"
    hdr = DB.get_message_by_name("ACCEL_ARRAY_HDR")
    version = hdr.get_signal_by_name("LayoutVersion")
    assert (version.minimum, version.maximum) == (1, 1)
    for k in range(12):
        name = f"ACCEL_ARRAY_{2 * (k // 2) + 1:02d}_{2 * (k // 2) + 2:02d}"
        sig = DB.get_message_by_name(name).get_signal_by_name(f"AccelCh{k + 1:02d}")
        assert (sig.scale, sig.minimum, sig.maximum, sig.unit) == (2e-5, -167.77216, 167.77214, "m/s^2")
    with pytest.raises(ValueError, match="1 to 12 channels, not 13"):
        alphanav_array_map(13)


def test_an_epoch_gives_one_sample_with_cantools_values_in_order_and_the_sensor_time() -> None:
    dec = _decoder(6)
    frames = _epoch(9, 2_500_000, F6)
    (s,) = _feed(dec, frames, 3.0)
    assert isinstance(s, AccelArraySample)
    decoded: dict[str, float] = {}
    for m in frames[1:]:
        decoded.update(DB.decode_message(m.arbitration_id, m.data))  # type: ignore[arg-type]
    assert s.f_k == tuple(decoded[f"AccelCh{k + 1:02d}"] for k in range(6))
    assert all(abs(a - b) <= 1e-5 for a, b in zip(s.f_k, F6, strict=True))  # half a resolution step
    assert (s.time, s.time_sensor, s.time_receive, s.source, s.seq) == (2.5, 2.5, 3.0, "arr", 9)
    # an odd count: 5 channels use half of the third frame
    (s5,) = _feed(_decoder(5), _epoch(0, 0, F6[:5]), 0.0)
    assert len(s5.f_k) == 5  # type: ignore[union-attr]


def test_bad_epochs_are_counted_by_reason_and_the_rest_kept() -> None:
    dec = _decoder(6)
    good = [_epoch(c, 1000 * c, F6) for c in range(12)]
    frames = [
        *good[0],
        *_epoch(1, 1000, F6, status=0x02),  # sensor fault
        *_epoch(2, 2000, F6, version=2),  # another layout version: outside the declared range
        *_epoch(3, 3000, F6, skip=1),  # a channel frame lost
        *good[4],
        good[4][2],  # a frame twice
        *good[6],  # epoch 5 lost
        *_epoch(7, 6000, F6),  # time does not advance past epoch 6
        *good[8],
    ]
    bad = DB.get_message_by_name("ACCEL_ARRAY_01_02")
    frames.append(can.Message(arbitration_id=bad.frame_id, is_extended_id=False, data=bytes(6)))
    out = [_feed(dec, [m], 0.001 * i) for i, m in enumerate(frames)]
    samples = [s for chunk in out for s in chunk]
    assert [s.seq for s in samples] == [0, 4, 6, 8]
    dec.flush()
    assert dec.rejections.snapshot() == {
        "bad_status": 1,
        "out_of_range": 1,
        "incomplete_epoch": 1,
        "duplicate": 1,
        "sequence_gap": 1,
        "time_backwards": 1,
        "bad_length": 1,
    }
    assert dec.health()["groups"]["accel_array"]["lost_epochs"] == 1  # type: ignore[index]
    assert dec.frames == dec.parts_used + dec.parts_discarded + dec.parts_pending


def test_a_map_naming_what_the_dbc_lacks_is_refused_naming_the_channel() -> None:
    bad = ArrayMap(
        channels=(
            SignalRef(message="ACCEL_ARRAY_01_02", signal="AccelCh01"),
            SignalRef(message="ACCEL_ARRAY_01_02", signal="AccelCh3"),
        ),
        time_message="ACCEL_ARRAY_HDR",
        time_signal="TimeStamp",
    )
    with pytest.raises(ValueError, match=r"signals\.accel_array\.channels\[1\]: message ACCEL_ARRAY_01_02 has no"):
        CanDecoder(CanConfig(signals=SignalMap(accel_array=bad)))
    rate = ArrayMap(channels=(SignalRef(message="GYRO_XY", signal="AngRateX"),), counter_signal="", time_message="")
    with pytest.raises(ValueError, match="channels"):
        CanDecoder(CanConfig(signals=SignalMap(accel_array=rate), time_policy="receive"))
    with pytest.raises(ValueError, match="set one of them"):
        CanConfig(signals=SignalMap(accel_array=alphanav_array_map(6)), array_channels=12)


USER_DBC = """VERSION "vendor-array"
BS_:
BU_: ARR
BO_ 2566914305 ARRAY_FD: 32 ARR
 SG_ Seq : 7|8@0+ (1,0) [0|255] "" ARR
 SG_ TimeMs : 15|16@0+ (1,0) [0|65535] "ms" ARR
 SG_ A0 : 31|16@0- (0.001,0) [-32|32] "g" ARR
 SG_ A1 : 47|16@0- (0.001,0) [-32|32] "g" ARR
 SG_ A2 : 63|16@0- (0.001,0) [-32|32] "g" ARR
 SG_ A3 : 79|16@0- (0.001,0) [-32|32] "g" ARR
 SG_ A4 : 95|16@0- (0.001,0) [-32|32] "g" ARR
 SG_ A5 : 111|16@0- (0.001,0) [-32|32] "g" ARR
 SG_ A6 : 127|16@0- (0.001,0) [-32|32] "g" ARR
BA_DEF_ BO_ "VFrameFormat" ENUM {formats};
BA_ "VFrameFormat" BO_ 2566914305 15;
""".replace(
    "{formats}",
    ",".join(['"StandardCAN"', '"ExtendedCAN"', *['"reserved"'] * 12, '"StandardCAN_FD"', '"ExtendedCAN_FD"']),
)


def test_a_users_dbc_maps_its_own_channels_in_its_own_units_order_and_sign(tmp_path: Path) -> None:
    """Big-endian, extended id, CAN FD, g units, a 16-bit ms clock; channels mapped out of order, one reversed."""
    path = tmp_path / "vendor.dbc"
    path.write_text(USER_DBC)
    order = [6, 0, 1, 2, 3, 4]  # A6 first; A5 reversed
    channels = tuple(SignalRef(message="ARRAY_FD", signal=f"A{k}", sign=-1 if k == 4 else 1) for k in order)
    amap = ArrayMap(channels=channels, counter_signal="Seq", time_message="ARRAY_FD", time_signal="TimeMs")
    dec = CanDecoder(CanConfig(source="v", dbc_path=str(path), signals=SignalMap(accel_array=amap)))
    db = cantools.database.load_file(str(path))
    m = db.get_message_by_name("ARRAY_FD")
    g = [0.1 * k - 0.3 for k in range(7)]
    data = m.encode({"Seq": 4, "TimeMs": 1234, **{f"A{k}": g[k] for k in range(7)}})
    (s,) = _feed(dec, [can.Message(arbitration_id=m.frame_id, is_extended_id=True, is_fd=True, data=data)], 1.0)
    assert isinstance(s, AccelArraySample)
    expect = [(-1 if k == 4 else 1) * round(g[k], 3) * 9.80665 for k in order]
    assert all(math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12) for a, b in zip(s.f_k, expect, strict=True))
    assert s.time == pytest.approx(1.234)
