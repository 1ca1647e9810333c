"""MAVLink ODOMETRY out: read back by pymavlink in a fake autopilot process over a real UDP socket, TIMESYNC
answered on the fake autopilot's clock; the clock offset applied; frames, covariances, counters as the state's."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from alphanav.drivers.mavlink.config import LinkConfig
from alphanav.drivers.mavlink.dialect import mavlink
from alphanav.drivers.mavlink.odometry import (
    OdometryOutConfig,
    OdometryOutput,
    euler_error_map,
    odometry_fields,
    upper_triangle,
)
from alphanav.estimator.health import Health
from alphanav.estimator.indices import N_STATES
from alphanav.estimator.rotation import dcm_to_euler, euler_to_quat, qexp, quat_to_dcm
from alphanav.estimator.state import Mode, NavState, TestRatios

ROOT = Path(__file__).resolve().parents[3]
AP_OFFSET_S = 1000.0  # the fake autopilot's boot clock runs 1000 s behind this host's monotonic clock


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _state(seq: int, t: float, *, health: int = 0, covariance: bool = True) -> NavState:
    rng = np.random.default_rng(seq)
    A = rng.normal(size=(N_STATES, N_STATES)) * 0.05
    P = A @ A.T + np.eye(N_STATES) * 1e-3
    q = euler_to_quat(math.radians(10.0), math.radians(-5.0), math.radians(120.0))
    return NavState(
        time=t,
        seq=seq,
        mode=Mode.AAINS,
        lat=0.8246 + seq * 1e-8,
        lon=0.1492,
        height=400.0,
        v_eb_n=(5.0, -2.0, 0.5),
        q_nb=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        omega_ib_b=(0.01, -0.02, 0.3),
        alpha_ib_b=(0.1, 0.2, 0.3),
        accel_bias_b=(0.0, 0.0, 0.0),
        angular_accel_bias_b=(0.0, 0.0, 0.0),
        gyro_bias_b=(0.0, 0.0, 0.0),
        std=tuple(np.sqrt(np.diag(P)).tolist()),
        health=health,
        test_ratios=TestRatios(),
        covariance=tuple(P.ravel().tolist()) if covariance else None,
    )


def test_euler_error_map_matches_finite_rotations() -> None:
    q = _state(0, 0.0).q_nb
    C = quat_to_dcm(np.array(q))
    M_inv = euler_error_map(q)
    rpy0 = np.array(dcm_to_euler(C))
    for eps in (np.array([1e-6, 0, 0]), np.array([0, 1e-6, 0]), np.array([0, 0, 1e-6]), np.array([3e-7, -2e-7, 5e-7])):
        rpy = np.array(dcm_to_euler(quat_to_dcm(qexp(eps)) @ C))  # C_est = (I + [eps x]) C_true
        assert np.allclose(rpy - rpy0, M_inv @ eps, atol=1e-12)


def test_upper_triangle_layout() -> None:
    C = np.arange(36.0).reshape(6, 6)
    tri = upper_triangle(C)
    assert len(tri) == 21 and tri[:6] == [0, 1, 2, 3, 4, 5] and tri[6:11] == [7, 8, 9, 10, 11] and tri[-1] == 35


def test_config_refusals() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        OdometryOutConfig(rate_hz=0.0)
    with pytest.raises(ValueError, match="autopilot"):
        OdometryOutConfig(autopilot="inav")
    with pytest.raises(ValueError, match="live link"):
        OdometryOutConfig(link=LinkConfig(url="flight.tlog"))
    assert OdometryOutConfig(autopilot="ardupilot").frame_ids == (
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_BODY_FRD,
    )
    assert OdometryOutConfig().frame_ids == (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD)


def test_odometry_read_back_by_pymavlink_with_timesync_offset_applied() -> None:
    port = _free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.drivers.mavlink.fake_autopilot", "--port", str(port),
         "--clock-offset-s", str(AP_OFFSET_S)],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None and proc.stdin is not None
        assert json.loads(proc.stdout.readline())["event"] == "ready"
        cfg = OdometryOutConfig(
            enabled=True,
            link=LinkConfig(url=f"udpout:127.0.0.1:{port}", heartbeat_interval_s=0.2, timesync_interval_s=0.05),
            rate_hz=50.0,
        )
        with OdometryOutput(cfg) as out:
            deadline = time.monotonic() + 20.0
            while out.counters()["timesync_answers"] < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert out.counters()["timesync_answers"] >= 3, out.counters()
            rtt = out.offset.round_trip_s
            assert rtt is not None
            t0 = time.monotonic()
            states = [_state(k, t0 + k * 0.01) for k in range(50)]  # 100 Hz in; 50 Hz out: every other
            states[30] = replace(states[30], health=int(Health.GPS_RESET))  # a reset: counter +1
            for s in states:
                out.publish(s)
            assert out.flush(10.0)
            counters = out.counters()
            offset = out.offset.estimate
        assert counters["sent"] == 25 and counters["dropped.no_timesync"] == 0, counters
        # every datagram read by the fake autopilot before it is told to stop (it exits by itself after 60 s)
        received = []
        while sum(r["event"] == "odometry" for r in received) < 25:
            line = proc.stdout.readline()
            if not line:
                break
            received.append(json.loads(line))
        proc.stdin.close()
    finally:
        if proc.stdin is not None and not proc.stdin.closed:
            proc.stdin.close()
        proc.wait(10)
        if proc.stdout is not None:
            proc.stdout.close()
    odo = [r for r in received if r["event"] == "odometry"]
    assert len(odo) == 25
    assert offset is not None and abs(offset - AP_OFFSET_S) <= rtt / 2 + 1e-6  # TIMESYNC's error bound
    sent = states[::2]
    origin = (sent[0].lat, sent[0].lon, sent[0].height)
    for msg, state in zip(odo, sent, strict=True):
        # the autopilot's clock: the state's host time minus the offset, within the round trip's bound
        assert abs(msg["time_usec"] * 1e-6 - (state.time - AP_OFFSET_S)) <= rtt / 2 + 2e-6
        assert (msg["frame_id"], msg["child_frame_id"]) == (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD)
        f = odometry_fields(state, origin)
        assert msg["x"] == pytest.approx(f.x, abs=1e-6) and msg["y"] == pytest.approx(f.y, abs=1e-6)
        assert msg["q"] == pytest.approx(list(state.q_nb), abs=1e-7)  # float32 on the wire
        assert [msg["vx"], msg["vy"], msg["vz"]] == pytest.approx(list(f.v_b), rel=1e-6)
        assert msg["pose_covariance"] == pytest.approx(f.pose_covariance, rel=1e-6, abs=1e-12)
        assert msg["velocity_covariance"] == pytest.approx(f.velocity_covariance, rel=1e-6, abs=1e-12)
        assert msg["estimator_type"] == mavlink.MAV_ESTIMATOR_TYPE_GPS_INS and 1 <= msg["quality"] <= 100
    # at rest the velocity covariance is the NED velocity block rotated into the body: C_bn P_vv C_bn^T
    P = np.array(sent[0].covariance).reshape(N_STATES, N_STATES)
    C_nb = quat_to_dcm(np.array(sent[0].q_nb))
    at_rest = odometry_fields(replace(sent[0], v_eb_n=(0.0, 0.0, 0.0)), origin)
    expected = C_nb.T @ P[3:6, 3:6] @ C_nb
    assert at_rest.velocity_covariance[:3] == pytest.approx(expected[0].tolist(), rel=1e-12)
    assert [m["reset_counter"] for m in odo] == [0] * 15 + [1] * 10  # the reset in state 30, the 16th sent


def test_outgoing_messages_are_signed_when_signing_is_configured() -> None:
    """Every datagram carries a MAVLink 2 signature that pymavlink, given the key, accepts."""
    import socket

    from pymavlink.dialects.v20 import common as mavlink2

    from alphanav.drivers.mavlink.config import SigningConfig

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(10.0)
        port = sock.getsockname()[1]
        signing = SigningConfig(passphrase="alphanav-test", link_id=7)
        cfg = OdometryOutConfig(
            enabled=True,
            link=LinkConfig(url=f"udpout:127.0.0.1:{port}", heartbeat_interval_s=1.0, timesync_interval_s=1.0),
            require_timesync=False,
            signing=signing,
        )
        with OdometryOutput(cfg) as out:
            out.publish(_state(0, time.monotonic()))
            assert out.flush(10.0)
            datagrams = []
            kinds: set[str] = set()
            reader = mavlink2.MAVLink(None)
            reader.signing.secret_key = signing.secret_key()
            reader.signing.allow_unsigned_callback = lambda *_: False
            while "ODOMETRY" not in kinds:
                data = sock.recv(4096)
                datagrams.append(data)
                for msg in reader.parse_buffer(data) or []:
                    kinds.add(msg.get_type())
    assert {"ODOMETRY", "TIMESYNC", "HEARTBEAT"} <= kinds
    for d in datagrams:
        assert d[0] == 0xFD and d[2] & 0x01, "a MAVLink 2 frame without the signed flag"
        assert d[-13] == 7  # the link id of the signature
    assert reader.signing.goodsig_count >= len(datagrams) and reader.signing.badsig_count == 0
