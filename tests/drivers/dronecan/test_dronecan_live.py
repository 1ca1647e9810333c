"""A real DroneCAN node (the ``dronecan`` library's) on python-can's virtual bus, read by alphanav's live source:
the samples equal what the node sent, to the message fields' quantization."""

from __future__ import annotations

import math
import time
import uuid

import numpy as np
import pytest

from alphanav.drivers.can.config import BusConfig
from alphanav.drivers.dronecan import DroneCanConfig, open_source
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.dronecan.peer import LibraryNode, fix2, node_status, raw_imu, triad

DEG = math.pi / 180.0

# the library's python-can driver opens its bus with the older keyword
pytestmark = pytest.mark.filterwarnings("ignore:The .bustype. argument is deprecated:DeprecationWarning")


def _f16(x: float) -> float:
    return float(np.float16(x))


def _f32(x: float) -> float:
    return float(np.float32(x))


def _poll_until(src: object, n: int) -> list[Sample]:
    """Poll until ``n`` samples came (the bound only stops a broken test from hanging)."""
    out: list[Sample] = []
    end = time.monotonic() + 20.0
    while len(out) < n and time.monotonic() < end:
        out.extend(src.poll(0.05))  # type: ignore[attr-defined]
    return out


@pytest.fixture
def channel() -> str:
    return f"dronecan-{uuid.uuid4().hex[:8]}"


def test_library_node_fix2_rawimu_nodestatus(channel: str) -> None:
    rng = np.random.default_rng(7)
    cfg = DroneCanConfig(source="uav", bus=BusConfig(interface="virtual", channel=channel), time_policy="sensor")
    fixes, imus, triads = [], [], []
    for k in range(20):
        t_us = 1_000_000 + k * 10_000
        lat_deg, lon_deg = 32.0 + rng.uniform(-1, 1), 34.8 + rng.uniform(-1, 1)
        cov = [float(c) for c in rng.uniform(0.01, 4.0, 6)]
        fixes.append(
            fix2(
                timestamp_usec=t_us,
                latitude_deg_1e8=round(lat_deg * 1e8),
                longitude_deg_1e8=round(lon_deg * 1e8),
                height_ellipsoid_mm=round(rng.uniform(-50, 3000) * 1000),
                ned_velocity=[float(v) for v in rng.normal(0, 10, 3)],
                status=3,
                mode=2,
                sub_mode=1,
                sats_used=int(rng.integers(4, 40)),
                covariance=cov,
            )
        )
        dt = 0.0025
        imus.append(
            raw_imu(
                timestamp_usec=t_us + 5000,
                integration_interval=dt,
                rate_gyro_integral=[float(v) * dt for v in rng.normal(0, 1, 3)],
                accelerometer_integral=[float(v) * dt for v in rng.normal([0, 0, -9.8], 1)],
                rate_gyro_latest=[0.0, 0.0, 0.0],
                accelerometer_latest=[0.0, 0.0, 0.0],
            )
        )
        triads.append(triad(timestamp_usec=t_us + 6000, angular_acceleration=[float(v) for v in rng.normal(0, 3, 3)]))
    messages: list[object] = [node_status(uptime_sec=5, health=0, mode=0, vendor_specific_status_code=77)]
    for f, i, a in zip(fixes, imus, triads, strict=True):
        messages += [f, i, a]
    messages.append(node_status(uptime_sec=6, health=1, mode=0))
    with open_source(cfg) as src, LibraryNode(interface="virtual", channel=channel, node_id=42) as node:
        node.broadcast(messages)
        got = _poll_until(src, 80)
        health = src.health()
    assert len(got) == 80
    gps = [s for s in got if isinstance(s, GpsFix)]
    rates = [s for s in got if isinstance(s, AngularRate)]
    forces = [s for s in got if isinstance(s, SpecificForce)]
    alphas = [s for s in got if isinstance(s, AngularAcceleration)]
    assert len(gps) == len(rates) == len(forces) == len(alphas) == 20
    for s, m in zip(gps, fixes, strict=True):
        assert s.source == "uav"
        assert s.time == s.time_sensor == m.timestamp.usec * 1e-6
        assert s.lat == m.latitude_deg_1e8 * 1e-8 * DEG
        assert s.lon == m.longitude_deg_1e8 * 1e-8 * DEG
        assert s.height == m.height_ellipsoid_mm * 1e-3
        assert s.v_eb_n == tuple(_f32(v) for v in m.ned_velocity)
        c = [_f16(x) for x in m.covariance]
        assert s.pos_std_ne == math.sqrt(max(c[0], c[1]))
        assert s.pos_std_d == math.sqrt(c[2])
        assert s.vel_std == math.sqrt(max(c[3:]))
        assert s.fix_type == 6  # RTK fixed
        assert s.num_sats == m.sats_used
    for w, f, m in zip(rates, forces, imus, strict=True):
        dt = _f32(m.integration_interval)
        assert w.time == f.time == m.timestamp.usec * 1e-6
        assert w.omega_ib_b == tuple(_f32(v) / dt for v in m.rate_gyro_integral)
        assert f.f_ib_b == tuple(_f32(v) / dt for v in m.accelerometer_integral)
        assert w.seq == f.seq
    for a, m in zip(alphas, triads, strict=True):
        assert a.alpha_ib_b == tuple(_f32(v) for v in m.angular_acceleration)
    assert [s.seq for s in gps] == list(range(1, 21))
    assert health.rejected_total == 0, health.rejected
    assert health.link.value == "up" and health.opens == 1
    detail: dict = dict(health.detail)  # type: ignore[type-arg]
    node_42 = detail["nodes"]["42"]
    assert node_42["health"] == "warning" and node_42["uptime_s"] == 6 and node_42["statuses"] == 2
    assert detail["inputs"]["gps"]["node_id"] == 42
    assert health.frames == detail["frames_consumed"] and health.counts["frames_pending"] == 0
    assert detail["bus"]["kernel_filters"] is True
