"""The simulator's options for the daemon's demo: GPS-only MAVLink, encoders for the live sender, and the smooth
step's fast paths (long runs with many flips), which must give exactly the numbers of the general evaluation."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from alphanav.drivers.mavlink.generated import alphanav as mavlink
from alphanav.tools.sim import simulate
from alphanav.tools.sim.curves import SmoothStep
from alphanav.tools.sim.live import LiveSender, UdpLink
from alphanav.tools.sim.mavlink_out import MavlinkEncoder


@pytest.mark.parametrize("integrations", [0, 1, 2, 3])
@pytest.mark.parametrize("times", [np.linspace(-3.0, -1.0, 9), np.linspace(5.0, 6.0, 11)])
def test_smooth_step_fast_paths_equal_the_general_evaluation(integrations: int, times: np.ndarray) -> None:
    step = SmoothStep(0.5, 0.55, -2.0 * np.pi, integrations)
    fast = step.jet(times, 4).data
    # one time inside the step forces the general path for all of them
    general = step.jet(np.concatenate([times, [0.7]]), 4).data[:, :-1]
    assert fast.tobytes() == general.tobytes()


def test_a_gps_only_mavlink_encoder_and_a_live_sender_with_it() -> None:
    result = simulate("car-figure8", duration_s=0.5, seed=2, grade="ideal", gps_rate_hz=10.0)
    packets = MavlinkEncoder(gps_message="HIL_GPS", include_imu=False).encode(result)
    parser = mavlink.MAVLink(None)
    kinds = [parser.parse_buffer(p.item)[0].get_type() for p in packets]  # type: ignore[index]
    assert kinds == ["HIL_GPS"] * 5
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(10.0)
        encoder = MavlinkEncoder(gps_message="HIL_GPS", include_imu=False)
        sender = LiveSender(result, udp=UdpLink(port=rx.getsockname()[1]), speed=5.0, mavlink_encoder=encoder)
        with sender:
            got = [rx.recv(512) for _ in range(5)]
            assert sender.join(timeout=10.0)
    assert sender.sent_mavlink == 5
    assert [parser.parse_buffer(g)[0].get_type() for g in got] == ["HIL_GPS"] * 5  # type: ignore[index]
