"""A daemon killed (SIGKILL) and started again on a live stream: the second one starts in motion and converges.

Issue 14: "a daemon restarted mid-run (process killed and started again on the live stream) converges the same
way" as a start in motion (horizontal error < 1 m and heading error < 2 deg within 30 s, default sigmas). The
stream is simulated MAVLink HIL over UDP (car-figure8, the industrial grade with its gyro biases, 200 Hz, HIL_GPS
with its NED velocity), sent by two live senders from one simulator: the first up to 12 s to the first daemon,
which is then killed; 2 s of the run are never sent (what a restart loses); the second daemon, started on the same
port with the same configuration, gets the rest (14 s to 48 s). Nothing here depends on how fast the machine is:
each phase waits for what the daemon published (the timeouts are hang guards), the senders pace on simulated time
and the daemon's queue holds the whole run.
"""

from __future__ import annotations

import math
import signal
import socket
from pathlib import Path

import numpy as np
import pytest

from alphanav.bridge.testing import free_tcp_port
from alphanav.estimator import earth
from alphanav.tools.daemon.output import read_states
from alphanav.tools.sim import SimResult, Simulator, simulate
from alphanav.tools.sim.live import LiveSender, UdpLink
from alphanav.tools.sim.mavlink_out import MavlinkEncoder
from alphanav.tools.sim.presets import grade_errors
from tests.integration.daemon_process import daemon_process, subscriber
from tests.integration.test_daemon_process import Collector

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick

RATE_HZ, DURATION_S, SEED = 200.0, 48.0, 3
KILL_AT_S, LOST_S = 12.0, 2.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _config(udp: int, endpoint: str) -> str:
    """MAVLink HIL in, AAINS with the gyro bias states (real gyros), every other estimator setting its default."""
    return f"""
[[mavlink]]
name = "hil"
link = {{ url = "udpin:127.0.0.1:{udp}", heartbeat_interval_s = 1.0, timesync_interval_s = 1.0 }}
imus = [{{ message = "HIGHRES_IMU", id = 0 }}]
angular_accels = [{{ id = 0 }}]
gps = [{{ message = "HIL_GPS", pos_std_ne_m = 1.3, pos_std_d_m = 2.6, vel_std_mps = 0.05 }}]
time = {{ policy = "sensor", offset_s = 0.0 }}

[estimator]
mode = "AAINS"
gyro_bias_states = true

[estimator.noise]
gyro_rate_hz = {RATE_HZ}

[pipeline]
queue_depth = 100000

[zenoh]
mode = "peer"
listen = ["{endpoint}"]
multicast_scouting = false

[output]
vehicle = "restart"
max_rate_hz = 20.0
"""


def _yaw(q: np.ndarray | list[float]) -> float:
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _sender(chunks: list[SimResult], udp: int) -> LiveSender:
    enc = MavlinkEncoder(gps_message="HIL_GPS")
    return LiveSender(chunks, udp=UdpLink(port=udp), speed=4.0, mavlink_encoder=enc)


def test_a_daemon_killed_and_restarted_on_a_live_stream_converges(tmp_path: Path) -> None:
    errors = grade_errors("industrial")
    sim = Simulator("car-figure8", duration_s=DURATION_S, seed=SEED, errors=errors, rate_hz=RATE_HZ)
    per_s = round(RATE_HZ)
    first = [sim.next_chunk(per_s) for _ in range(round(KILL_AT_S))]
    for _ in range(round(LOST_S)):
        sim.next_chunk(per_s)  # never sent: the stream goes on while no daemon listens
    rest = list(sim.chunks(1.0))
    udp, endpoint = _free_udp_port(), f"tcp/127.0.0.1:{free_tcp_port()}"
    config = tmp_path / "restart.toml"
    config.write_text(_config(udp, endpoint))

    got_a = Collector()
    with daemon_process("--config", str(config)) as a:
        a.wait_event("started")
        with subscriber(endpoint, "restart", tmp_path, got_a), _sender(first, udp) as s1:
            assert s1.join(timeout=300.0)  # a hang guard
            assert got_a.wait_for_time(KILL_AT_S - 1.0, 120.0), "the first daemon never got to the kill time"
        a.proc.send_signal(signal.SIGKILL)
        assert a.wait() == -signal.SIGKILL
    got_b = Collector()
    out = tmp_path / "b.jsonl"
    with daemon_process("--config", str(config), "--out", str(out)) as b:
        b.wait_event("started")
        with subscriber(endpoint, "restart", tmp_path, got_b), _sender(rest, udp) as s2:
            assert s2.join(timeout=300.0)
            assert got_b.wait_for_time(DURATION_S - 0.5, 120.0), "the second daemon never got to the end"
        b.proc.send_signal(signal.SIGTERM)
        assert b.wait() == 0
    states = read_states(out)
    t_first = float(states[0]["time"])  # type: ignore[arg-type]
    assert KILL_AT_S + LOST_S <= t_first < KILL_AT_S + LOST_S + 3.0  # it started on the stream, mid-run

    tr = simulate("car-figure8", duration_s=DURATION_S, seed=SEED, errors=errors, rate_hz=RATE_HZ).truth
    late_h, late_yaw = [], []
    for st in states:
        t = float(st["time"])  # type: ignore[arg-type]
        since = t - t_first
        if since < 20.0:
            continue
        i = round(t * RATE_HZ)
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st["lat"], st["lon"], st["height"])
        late_h.append(math.hypot(dp[0], dp[1]))
        if since >= 27.0:
            d = math.degrees(_yaw(st["q_nb"]) - _yaw(tr.q_nb[i]))  # type: ignore[arg-type]
            late_yaw.append(abs((d + 180.0) % 360.0 - 180.0))
    assert len(late_h) > 1000 and late_yaw
    assert max(late_h) < 1.0, f"horizontal error 20-30+ s after the restart up to {max(late_h):.2f} m"
    assert float(np.median(late_yaw)) < 2.0, f"heading error 27+ s after the restart {np.median(late_yaw):.2f} deg"
