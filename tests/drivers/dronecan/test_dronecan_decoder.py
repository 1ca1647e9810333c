"""The DroneCAN decoder's checks: nonsense from a node is a counted rejection with its reason; node health,
node-id conflicts and silent nodes reported; the transfer's timestamp against the receive time; replay of logs."""

from __future__ import annotations

import math
from pathlib import Path

import can
import pytest

from alphanav.drivers.dronecan import DroneCanConfig, DroneCanDecoder, InputMap, open_replay
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.dronecan.peer import fix2, frames_of, node_status, raw_imu, triad

NAN = float("nan")


def _fix(**kw: object) -> object:
    fields: dict[str, object] = {
        "timestamp_usec": 5_000_000,
        "latitude_deg_1e8": 3_200_000_000,
        "longitude_deg_1e8": 3_480_000_000,
        "height_ellipsoid_mm": 10_000,
        "ned_velocity": [1.0, 0.0, 0.0],
        "status": 3,
        "sats_used": 9,
        "covariance": [1.0, 1.0, 4.0, 0.25, 0.25, 0.25],
    }
    fields.update(kw)
    return fix2(**fields)


class Bus:
    """Frames from nodes, with transfer ids counted per (node, message) and receive times of our choosing."""

    def __init__(self, **config: object) -> None:
        config.setdefault("source", "t")
        self.dec = DroneCanDecoder(DroneCanConfig(**config))  # type: ignore[arg-type]
        self._tids: dict[tuple[int, str], int] = {}
        self.frames: list[tuple[can.Message, float]] = []

    def send(self, msg: object, t: float, node: int = 10) -> list[Sample]:
        key = (node, type(msg).__name__ + str(msg._type))  # type: ignore[attr-defined]
        tid = self._tids.get(key, 0)
        self._tids[key] = tid + 1
        out: list[Sample] = []
        for f in frames_of(msg, node_id=node, transfer_id=tid):
            self.frames.append((f, t))
            self.dec.feed(f, t, out)
        return out

    @property
    def rejected(self) -> dict[str, int]:
        return dict(self.dec.rejections.counts)


@pytest.mark.parametrize(
    ("fields", "reason"),
    [
        ({"covariance": [1.0, -1.0, 4.0, 0.25, 0.25, 0.25]}, "bad_covariance"),
        ({"covariance": []}, "bad_covariance"),
        ({"covariance": [1.0, 2.0, 3.0]}, "bad_covariance"),
        ({"covariance": [NAN]}, "bad_covariance"),
        ({"status": 0}, "no_fix"),
        ({"status": 1}, "no_fix"),
        ({"status": 2}, "no_fix"),
        ({"ned_velocity": [NAN, 0.0, 0.0]}, "not_finite"),
        ({"ned_velocity": [float("inf"), 0.0, 0.0]}, "out_of_range"),  # the library packs inf as float32 max
        ({"latitude_deg_1e8": 9_100_000_000}, "out_of_range"),
    ],
)
def test_fix2_nonsense_is_a_counted_rejection(fields: dict[str, object], reason: str) -> None:
    bus = Bus(time_policy="receive")
    assert bus.send(_fix(**fields), 1.0) == []
    assert bus.rejected == {reason: 1}
    assert "node 10" in bus.dec.rejections.last_detail[reason]
    assert len(bus.send(_fix(), 1.1)) == 1  # the next good one goes through


def test_fix2_covariance_lengths_and_2d_fixes() -> None:
    bus = Bus(time_policy="receive", min_fix_status=2)
    (one,) = bus.send(_fix(covariance=[4.0]), 1.0)
    (two,) = bus.send(_fix(covariance=[4.0, 0.25]), 1.1)
    full = [0.0] * 36
    for i, v in enumerate([1.0, 9.0, 16.0, 0.25, 0.5, 1.0]):
        full[i * 7] = v
    (six,) = bus.send(_fix(covariance=full, status=2), 1.2)
    assert isinstance(one, GpsFix) and isinstance(two, GpsFix) and isinstance(six, GpsFix)
    assert (one.pos_std_ne, one.pos_std_d, one.vel_std) == (2.0, 2.0, 2.0)
    assert (two.pos_std_ne, two.pos_std_d, two.vel_std) == (2.0, 2.0, 0.5)
    assert (six.pos_std_ne, six.pos_std_d, six.vel_std, six.fix_type) == (3.0, 4.0, 1.0, 2)


def test_raw_imu_latest_and_rotation_and_nan() -> None:
    rot = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    bus = Bus(time_policy="receive", imu_value="latest", C_bs=rot)
    imu = raw_imu(timestamp_usec=1000, rate_gyro_latest=[0.5, 0.25, 0.125], accelerometer_latest=[1.0, 2.0, -9.75])
    f, w = bus.send(imu, 1.0)  # in the order of the inputs: specific force, then angular rate
    assert isinstance(w, AngularRate) and isinstance(f, SpecificForce)
    assert w.omega_ib_b == (0.25, 0.5, -0.125)
    assert f.f_ib_b == (2.0, 1.0, 9.75)
    assert bus.send(raw_imu(timestamp_usec=2000, rate_gyro_latest=[NAN, 0.0, 0.0]), 1.1) == []
    assert bus.send(raw_imu(timestamp_usec=3000, covariance=[-1.0]), 1.2) == []
    assert bus.rejected == {"not_finite": 1, "bad_covariance": 1}


def test_vendor_triad_version_and_covariance() -> None:
    bus = Bus(time_policy="receive")
    (a,) = bus.send(triad(timestamp_usec=10, angular_acceleration=[0.5, -1.5, 2.25], covariance=[0.01] * 3), 1.0)
    assert isinstance(a, AngularAcceleration) and a.alpha_ib_b == (0.5, -1.5, 2.25)
    assert bus.send(triad(timestamp_usec=20, version=2, angular_acceleration=[0.0, 0.0, 0.0]), 1.1) == []
    assert bus.send(triad(timestamp_usec=30, angular_acceleration=[0.0, NAN, 0.0]), 1.2) == []
    assert bus.send(triad(timestamp_usec=40, angular_acceleration=[0.0, 0.0, 0.0], covariance=[-1.0]), 1.3) == []
    assert bus.rejected == {"bad_version": 1, "not_finite": 1, "bad_covariance": 1}


def test_node_health_restart_conflict_and_silence() -> None:
    bus = Bus(time_policy="receive", max_node_health=1)
    bus.send(node_status(uptime_sec=100, health=0), 0.0)
    assert len(bus.send(_fix(), 0.5)) == 1
    bus.send(node_status(uptime_sec=101, health=2), 1.0)  # ERROR: above max_node_health
    assert bus.send(_fix(), 1.5) == []
    assert bus.rejected == {"node_unhealthy": 1}
    bus.send(node_status(uptime_sec=1, health=0), 2.0)  # a reboot
    assert bus.dec.events["node_restart"] == 1 and bus.dec.events.get("node_conflict", 0) == 0
    bus.send(node_status(uptime_sec=102, health=0), 2.5)  # a second device on id 10 ...
    bus.send(node_status(uptime_sec=2, health=0), 3.0)  # ... and the first again
    h = bus.dec.health()
    assert bus.dec.events["node_conflict"] >= 1
    assert h["nodes"]["10"]["conflict"] is True  # type: ignore[index]
    assert "share this node id" in h["event_detail"]["node_conflict"]  # type: ignore[index]
    bus.send(node_status(uptime_sec=5), 4.0, node=11)
    bus.send(node_status(uptime_sec=7), 6.5, node=11)
    bus.send(node_status(uptime_sec=10), 8.0, node=11)  # node 10 said nothing since 3.0 s
    h = bus.dec.health()
    assert h["nodes"]["10"]["silent"] is True and h["nodes"]["11"]["silent"] is False  # type: ignore[index]
    assert bus.dec.events["node_silent"] == 1
    bus.send(node_status(uptime_sec=20, health=0), 8.5)
    assert bus.dec.health()["nodes"]["10"]["silent"] is False  # type: ignore[index]


def test_node_filters_and_configured_node() -> None:
    bus = Bus(time_policy="receive", nodes=(10, 12), gps=InputMap(message="uavcan.equipment.gnss.Fix2", node_id=12))
    assert bus.send(_fix(), 1.0, node=11) == []
    assert bus.send(_fix(), 1.1, node=10) == []
    assert len(bus.send(_fix(), 1.2, node=12)) == 1
    assert bus.dec.ignored.counts == {"filtered_node": 10}
    assert bus.rejected == {"other_node": 1}


def test_host_time_policy_maps_the_node_clock() -> None:
    """Timestamps on the node's clock, received with latency >= 1 ms: the time is the timestamp plus the offset."""
    bus = Bus(time_policy="host")
    times = []
    for k in range(50):
        usec = 2_000_000 + 10_000 * k
        latency = 0.001 + (0.004 if k % 5 else 0.0)
        (s,) = bus.send(_fix(timestamp_usec=usec), 100.0 + usec * 1e-6 + latency)
        times.append(s.time - usec * 1e-6)
    assert times[0] == pytest.approx(100.001, abs=1e-9)  # the first observation is the minimum so far
    assert all(t == pytest.approx(100.001, abs=1e-9) for t in times)
    assert bus.dec.health()["clock"]["10"]["method"] == "one_way"  # type: ignore[index]


def test_sensor_time_checks() -> None:
    bus = Bus(time_policy="sensor", time_offset_s=0.5, restart_confirm=2)
    (s,) = bus.send(_fix(timestamp_usec=1_000_000), 10.0)
    assert s.time == 1.5 and s.time_sensor == 1.0
    assert bus.send(_fix(timestamp_usec=1_000_000), 10.1) == []  # the same time again
    assert bus.send(_fix(timestamp_usec=0), 10.2) == []  # unknown time on the sensor clock
    assert bus.send(_fix(timestamp_usec=90_000_000), 10.3) == []  # 89 s ahead in 0.3 s
    (r,) = bus.send(_fix(timestamp_usec=90_100_000), 10.4)  # a second on the new timeline: the node restarted
    assert r.time_sensor == pytest.approx(90.1)
    assert bus.rejected == {"time_backwards": 1, "no_timestamp": 1, "time_jump": 1}


def test_the_gnss_time_of_the_latest_fix_is_reported() -> None:
    bus = Bus(time_policy="sensor")
    assert "gnss_time" not in bus.dec.health()["inputs"]["gps"]  # type: ignore[index]
    fix = _fix(gnss_time_standard=3, num_leap_seconds=18)
    fix.gnss_timestamp.usec = 1_419_000_000_123_456  # type: ignore[attr-defined]
    assert len(bus.send(fix, 10.0)) == 1
    assert bus.dec.health()["inputs"]["gps"]["gnss_time"] == {  # type: ignore[index]
        "usec": 1_419_000_000_123_456,
        "standard": "GPS",
        "leap_seconds": 18,
    }


def test_unmapped_services_anonymous_and_standard_frames_are_ignored() -> None:
    bus = Bus(time_policy="receive", gps=None)
    out: list[Sample] = []
    bus.dec.feed(can.Message(arbitration_id=0x1404272A, data=b"\x00" * 8, is_extended_id=True), 1.0, out)  # Fix2
    bus.dec.feed(can.Message(arbitration_id=0x123, data=b"\x00\xc0", is_extended_id=False), 1.0, out)
    bus.dec.feed(
        can.Message(arbitration_id=(1 << 24) | (5 << 16) | 0x80 | 3, data=b"\xc0", is_extended_id=True), 1.0, out
    )
    bus.dec.feed(can.Message(arbitration_id=(1 << 24) | (341 << 8), data=b"\xc0", is_extended_id=True), 1.0, out)
    bus.dec.feed(can.Message(arbitration_id=0x1, is_remote_frame=True, is_extended_id=True), 1.0, out)
    assert out == []
    assert bus.dec.ignored.counts == {
        "unmapped_type": 1,
        "standard_id": 1,
        "service_transfer": 1,
        "anonymous_transfer": 1,
    }
    assert bus.rejected == {"remote_frame": 1}


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_replay_of_a_log_gives_what_live_decoding_gave(tmp_path: Path, suffix: str) -> None:
    bus = Bus(time_policy="host")
    live: list[Sample] = []
    t0 = 1.8e9  # wall-clock epoch seconds, as python-can stamps frames (ASC files count from their start date)
    for k in range(20):
        usec = 1_000_000 + 20_000 * k
        live += bus.send(node_status(uptime_sec=k // 10), t0 + k * 0.02 + 0.001, node=10)
        live += bus.send(_fix(timestamp_usec=usec), t0 + usec * 1e-6 - 1.0 + 0.002)
        live += bus.send(raw_imu(timestamp_usec=usec + 5), t0 + usec * 1e-6 - 1.0 + 0.003, node=20)
    path = tmp_path / f"bus{suffix}"
    with can.Logger(path) as log:
        for msg, t in bus.frames:
            log.on_message_received(
                can.Message(
                    timestamp=t, arbitration_id=msg.arbitration_id, data=msg.data, is_extended_id=True, channel="can0"
                )
            )
    with open_replay(path, DroneCanConfig(source="t", time_policy="host")) as replay:
        replayed = list(replay)
        health = replay.health()
    assert len(live) == 60
    assert [type(s) for s in replayed] == [type(s) for s in live]
    # python-can's ASC writer keeps the start of the log to 0.1 s (its trigger block's date): compare from the start
    for a, b in zip(live, replayed, strict=True):
        assert a.time - live[0].time == pytest.approx(b.time - replayed[0].time, abs=2e-6)
        assert a.seq == b.seq
    if suffix != ".asc":
        assert replayed[0].time == pytest.approx(live[0].time, abs=2e-6)
    assert health.frames == len(bus.frames) and health.rejected_total == 0
    assert health.finished
    assert math.isfinite(health.detail["clock"]["10"]["offset_s"])  # type: ignore[index]
