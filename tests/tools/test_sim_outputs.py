"""Written files read back to the simulated values: CAN logs through python-can's LogReader and the DBC, the tlog
through pymavlink with the project dialect, the truth CSV through numpy; same seed, same bytes."""

from __future__ import annotations

import hashlib
import json
import math
import struct
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from alphanav.drivers.mavlink.generated import alphanav as mavlink
from alphanav.tools.cli import main
from alphanav.tools.sim import AngularAccelErrors, GyroErrors, SensorErrors, SimResult, Simulator, simulate
from alphanav.tools.sim.can_out import DBC_PATH, CanEncoder
from alphanav.tools.sim.files import write_run
from alphanav.tools.sim.timeline import EPOCH_S
from alphanav.tools.sim.truth_file import COLUMNS

DB = cantools.database.load_file(str(DBC_PATH))
_RES = {"AngAccel": 2e-4, "SpecForce": 2e-5, "AngRate": 5e-6}
_TRIAD_IDS = {"angular_accel": (256, 257, "AngAccel"), "accel": (258, 259, "SpecForce"), "gyro": (260, 261, "AngRate")}


def _errors() -> SensorErrors:
    """Consumer timing and GPS, a gyro that saturates in the flips, drops on two triads."""
    from alphanav.tools.sim.presets import consumer

    return SensorErrors(
        gyro=GyroErrors(noise_density_dps_rthz=0.014, drop_probability=0.01, range_dps=1000.0),
        angular_accel=AngularAccelErrors(noise_density_radps2_rthz=0.02, drop_probability=0.01),
        timing=consumer().timing,
        gps=consumer().gps,
    )


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3 s drone race with drops and saturation, all formats written in 0.7 s chunks."""
    out = tmp_path_factory.mktemp("sim")
    write_run(Simulator("drone-race", duration_s=3.0, seed=21, errors=_errors()), out, chunk_s=0.7)
    return out


@pytest.fixture(scope="module")
def result() -> SimResult:
    """The same run in one piece, for the expected values."""
    return simulate("drone-race", duration_s=3.0, seed=21, errors=_errors())


@pytest.mark.parametrize("fmt", ["log", "asc", "blf"])
def test_can_logs_decode_to_the_simulated_values(run_dir: Path, result: SimResult, fmt: str) -> None:
    frames = list(can.LogReader(run_dir / f"sim.{fmt}"))
    imu = result.imu
    by_id: dict[int, list[can.Message]] = {}
    for f in frames:
        by_id.setdefault(f.arbitration_id, []).append(f)
    for key, (xy_id, z_id, prefix) in _TRIAD_IDS.items():
        triad = getattr(imu, key)
        keep = ~triad.dropped
        xy = [DB.decode_message(xy_id, m.data) for m in by_id[xy_id]]
        zz = [DB.decode_message(z_id, m.data) for m in by_id[z_id]]
        assert len(xy) == len(zz) == int(keep.sum())
        got = np.array([[a[prefix + "X"], a[prefix + "Y"], b[prefix + "Z"]] for a, b in zip(xy, zz, strict=True)])
        np.testing.assert_allclose(got, triad.measured[keep], rtol=0, atol=_RES[prefix] / 2 + 1e-9)
        np.testing.assert_array_equal([a["Counter"] for a in xy], imu.seq[keep] % 256)
        np.testing.assert_array_equal([b["Counter"] for b in zz], imu.seq[keep] % 256)
        np.testing.assert_array_equal([b["TimeStamp"] for b in zz], imu.time_us[keep])
        np.testing.assert_array_equal([a["Status"] & 1 for a in xy], triad.saturated[keep].astype(int))
        stamps = np.array([m.timestamp for m in by_id[xy_id]])
        # python-can reads ASC timestamps relative to the first frame (epoch 0's, sent at its transmit time)
        origin = imu.time_transmit[0] if fmt == "asc" else -EPOCH_S
        np.testing.assert_allclose(stamps + origin, imu.time_transmit[keep], rtol=0, atol=2e-6)
    assert imu.gyro.saturated.any() and imu.gyro.dropped.any()
    # transmit order in the file
    ts = np.array([f.timestamp for f in frames])
    assert np.all(np.diff(ts) >= 0)


def test_can_gps_frames_decode_to_the_fixes(run_dir: Path, result: SimResult) -> None:
    frames = [f for f in can.LogReader(run_dir / "sim.log") if 288 <= f.arbitration_id <= 292]
    g, fx = result.gps, result.gps.fixes
    dec = {
        i: [DB.decode_message(i, f.data, decode_choices=False) for f in frames if f.arbitration_id == i]
        for i in range(288, 293)
    }
    assert len(dec[288]) == g.time_us.size == 30
    np.testing.assert_array_equal([d["TimeStamp"] for d in dec[288]], g.time_us)
    np.testing.assert_allclose([d["Latitude"] for d in dec[289]], np.degrees(fx.lat), atol=0.5e-7 + 1e-12)
    np.testing.assert_allclose([d["Longitude"] for d in dec[290]], np.degrees(fx.lon), atol=0.5e-7 + 1e-12)
    np.testing.assert_allclose([d["Height"] for d in dec[291]], fx.height, atol=0.5e-3 + 1e-9)
    vel = np.array([[d["VelN"], d["VelE"], d["VelD"]] for d in dec[292]])
    np.testing.assert_allclose(vel, fx.v_eb_n, atol=0.005 + 1e-9)
    assert all(d["HorizAcc"] == pytest.approx(fx.pos_std_ne, abs=0.005) for d in dec[289])
    assert all(d["Counter"] == s % 256 for d, s in zip(dec[292], g.seq, strict=True))


def test_values_beyond_a_signal_range_are_clipped_and_flagged() -> None:
    # a 2000 rad/s^2 bias is beyond the DBC's +-1677.7 rad/s^2 (the sensor itself has no range here)
    r = simulate(
        "static",
        duration_s=0.01,
        seed=0,
        errors=SensorErrors(angular_accel=AngularAccelErrors(bias_mradps2=(2e6, 0, -2e6))),
    )
    assert not r.imu.angular_accel.saturated.any()
    frames = [t.item for t in CanEncoder().encode(r)]
    xy = [DB.decode_message(256, f.data) for f in frames if f.arbitration_id == 256]
    z = [DB.decode_message(257, f.data) for f in frames if f.arbitration_id == 257]
    assert xy[0]["AngAccelX"] == pytest.approx(1677.7214) and xy[0]["Status"] == 1
    assert z[0]["AngAccelZ"] == pytest.approx(-1677.7216)


def _read_tlog(path: Path) -> list[tuple[int, object]]:
    data = path.read_bytes()
    parser = mavlink.MAVLink(None)
    out = []
    pos = 0
    while pos < len(data):
        (t_us,) = struct.unpack(">Q", data[pos : pos + 8])
        pos += 8
        length = data[pos + 1] + 12 + (13 if data[pos + 2] & 1 else 0)  # MAVLink 2 header 10 + crc 2
        msgs = parser.parse_buffer(data[pos : pos + length])
        assert msgs and len(msgs) == 1, f"bad packet at byte {pos}"
        out.append((t_us, msgs[0]))
        pos += length
    return out


def test_tlog_reads_back_with_the_dialect(run_dir: Path, result: SimResult) -> None:
    records = _read_tlog(run_dir / "sim.tlog")
    imu = result.imu
    hi = [m for _, m in records if m.get_type() == "HIGHRES_IMU"]
    aa = [m for _, m in records if m.get_type() == "ANGULAR_ACCELERATION"]
    gps = [m for _, m in records if m.get_type() == "GPS_RAW_INT"]
    both = ~(imu.accel.dropped & imu.gyro.dropped)
    assert len(hi) == int(both.sum())
    assert len(aa) == int((~imu.angular_accel.dropped).sum())
    assert len(gps) == result.gps.time_us.size
    f32 = lambda x: np.asarray(x, dtype=np.float32).astype(float)  # noqa: E731
    keep = ~imu.gyro.dropped[both]
    got_w = np.array([[m.xgyro, m.ygyro, m.zgyro] for m in hi])[keep]
    np.testing.assert_array_equal(got_w, f32(imu.gyro.measured[both][keep]))
    got_f = np.array([[m.xacc, m.yacc, m.zacc] for m in hi])
    np.testing.assert_array_equal(got_f, f32(imu.accel.measured[both]))
    fields = np.array([m.fields_updated for m in hi])
    np.testing.assert_array_equal(fields, np.where(imu.gyro.dropped[both], 0b000111, 0b111111))
    np.testing.assert_array_equal([m.time_usec for m in hi], imu.time_us[both])
    ka = ~imu.angular_accel.dropped
    np.testing.assert_array_equal(np.array([[m.xacc, m.yacc, m.zacc] for m in aa]), f32(imu.angular_accel.measured[ka]))
    assert all(m.get_msgId() == 52600 and m.id == 0 for m in aa)
    fx = result.gps.fixes
    np.testing.assert_allclose([m.lat for m in gps], np.degrees(fx.lat) * 1e7, atol=0.5)
    np.testing.assert_allclose([m.lon for m in gps], np.degrees(fx.lon) * 1e7, atol=0.5)
    np.testing.assert_allclose([m.alt_ellipsoid for m in gps], fx.height * 1e3, atol=0.5)
    np.testing.assert_allclose([m.vel for m in gps], np.hypot(fx.v_eb_n[:, 0], fx.v_eb_n[:, 1]) * 100, atol=0.5)
    cog = np.degrees(np.arctan2(fx.v_eb_n[:, 1], fx.v_eb_n[:, 0])) % 360 * 100
    np.testing.assert_allclose(np.array([m.cog for m in gps]), np.rint(cog) % 36000, atol=0)
    assert gps[0].h_acc == round(fx.pos_std_ne * 1e3) and gps[0].vel_acc == round(fx.vel_std * 1e3)
    assert {m.get_srcComponent() for m in gps} == {mavlink.MAV_COMP_ID_GPS}
    # sequence numbers count per component; the tlog is in transmit order
    seqs = [m.get_seq() for m in hi + aa]
    assert sorted(set(seqs)) == list(range(256))
    t = [t for t, _ in records]
    assert t == sorted(t) and t[0] >= EPOCH_S * 1e6


def test_truth_csv_reads_with_numpy(run_dir: Path, result: SimResult) -> None:
    path = run_dir / "sim_truth.csv"
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header) == COLUMNS
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    named = np.genfromtxt(path, delimiter=",", names=True)
    t = result.truth
    assert table.shape == (3000, len(COLUMNS))
    np.testing.assert_array_equal(named["lat_rad"], t.lat)
    np.testing.assert_array_equal(named["alpha_y_rps2"], t.alpha_ib_b[:, 1])
    np.testing.assert_array_equal(named["gyro_bias_z_rps"], result.imu.gyro.bias[:, 2])
    np.testing.assert_array_equal(named["qw"], t.q_nb[:, 0])
    meta = json.loads((run_dir / "sim_meta.json").read_text())
    assert meta["config"]["scenario"] == "drone-race" and meta["config"]["seed"] == 21
    assert meta["config"]["errors"]["gyro"]["range_dps"] == 1000.0
    assert set(meta["files"]) == {"sim.log", "sim.asc", "sim.blf", "sim.tlog", "sim_truth.csv"}


def _digests(d: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())}


@pytest.mark.slow
def test_same_seed_gives_identical_files_and_another_seed_does_not(tmp_path: Path) -> None:
    args = ["sim", "car-figure8", "--duration", "2", "--grade", "consumer", "--no-progress"]
    assert main([*args, "--seed", "5", "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--seed", "5", "--out", str(tmp_path / "b")]) == 0
    assert main([*args, "--seed", "6", "--out", str(tmp_path / "c")]) == 0
    a, b, c = (_digests(tmp_path / x) for x in "abc")
    assert len(a) == 6 and a == b
    for name in ("sim.log", "sim.asc", "sim.blf", "sim.tlog", "sim_truth.csv", "sim_meta.json"):
        assert a[name] != c[name], name
    first = (tmp_path / "a" / "sim.asc").read_text().splitlines()[0]
    assert first == "date Mon Jan 01 00:00:00.0 2024"


def test_cli_lists_and_rejects_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("static", "paper-fig14", "car-figure8", "drone-race", "vibration", "industrial"):
        assert name in out
    assert main(["sim", "nowhere", "--out", str(tmp_path)]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert main(["sim", "static", "--heading-deg", "10", "--param", "roll_deg=x", "--out", str(tmp_path)]) == 2
    assert main(["sim", "static", "--formats", "log,csv", "--out", str(tmp_path)]) == 2
    assert "unknown output format" in capsys.readouterr().err
    errors = tmp_path / "errors.toml"
    errors.write_text("[gyro]\nbias_dph = [100.0, 0.0, 0.0]\n[gps]\nlatency_ms = 10.0\n")
    out_dir = tmp_path / "o"
    assert (
        main(
            [
                "sim",
                "static",
                "--duration",
                "0.5",
                "--grade",
                "ideal",
                "--errors",
                str(errors),
                "--formats",
                "log",
                "--out",
                str(out_dir),
                "--no-progress",
                "--lat-deg",
                "-33.9",
            ]
        )
        == 0
    )
    meta = json.loads((out_dir / "sim_meta.json").read_text())
    assert meta["config"]["errors"]["gyro"]["bias_dph"] == [100.0, 0.0, 0.0]
    assert meta["config"]["start"]["lat_deg"] == -33.9 and meta["config"]["grade"] == "custom"
    named = np.genfromtxt(out_dir / "sim_truth.csv", delimiter=",", names=True)
    np.testing.assert_allclose(named["gyro_bias_x_rps"], math.radians(100 / 3600))
    np.testing.assert_allclose(named["lat_rad"], math.radians(-33.9))


def test_hil_sensor_and_hil_gps_variants_carry_the_same_values() -> None:
    from alphanav.tools.sim.mavlink_out import MavlinkEncoder

    r = simulate("car-figure8", duration_s=0.3, seed=4, grade="industrial")
    parser = mavlink.MAVLink(None)
    items = MavlinkEncoder(imu_message="HIL_SENSOR", gps_message="HIL_GPS").encode(r)
    msgs = [parser.parse_buffer(it.item)[0] for it in items]
    hs = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    hg = [m for m in msgs if m.get_type() == "HIL_GPS"]
    assert len(hs) == 300 and len(hg) == 3
    np.testing.assert_array_equal([m.zacc for m in hs], r.imu.accel.measured[:, 2].astype(np.float32))
    assert all(m.fields_updated == 0b111111 for m in hs)
    v = r.gps.fixes.v_eb_n
    np.testing.assert_allclose([[m.vn, m.ve, m.vd] for m in hg], v * 100, atol=0.5)
    with pytest.raises(ValueError, match="imu_message"):
        MavlinkEncoder(imu_message="RAW_IMU")  # type: ignore[arg-type]
