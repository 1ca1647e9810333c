"""Helpers for the bridge's tests and benchmarks (no Zenoh here): distinct navigation states, loopback ports.

:func:`distinct_nav_state` gives every field of a :class:`estimator.state.NavState` its own value, a function of
the sequence number only, so that a receiver can rebuild what was sent from ``seq`` and compare exactly, and a
field swapped with another, or a value rounded on the way, shows up as a difference.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable

from alphanav.estimator.health import Health
from alphanav.estimator.indices import N_STATES
from alphanav.estimator.state import Mode, NavState, TestRatios


def distinct_nav_state(seq: int, *, mode: Mode = Mode.AAINS, covariance: bool = False) -> NavState:
    """A valid NavState in which every number differs from every other one, and all of them change with ``seq``.

    Values are sevenths (not exact in binary, so a float that is rounded anywhere shows) plus ``seq`` thousandths;
    the attitude is a unit quaternion; latitude and longitude are plausible radians; ``health`` sets a few bits.

    Parameters
    ----------
    seq : int
        Sequence number, >= 0; also drives ``time`` (1 kHz from t = 100 s).
    covariance : bool
        Include a full 18x18 covariance (324 distinct numbers).
    """
    step = seq * 1.0e-3

    def v(k: int) -> float:
        return (k + 1) / 7.0 + step

    w, x, y, z = 0.9 + 1e-7 * (seq % 1000), 0.1 + v(0) * 1e-4, -0.2 - v(1) * 1e-4, 0.3 + v(2) * 1e-4
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    flags = Health.GYRO_REJECTED | Health.INPUT_HELD if seq % 2 else Health.DEAD_RECKONING
    return NavState(
        time=100.0 + step,
        seq=seq,
        mode=mode,
        lat=0.8246 + seq * 1.0e-9 + 1.0 / 7e6,
        lon=0.1492 + seq * 1.0e-9 + 2.0 / 7e6,
        height=400.0 + v(3),
        v_eb_n=(v(4), -v(5), v(6) * 0.1),
        q_nb=(w / norm, x / norm, y / norm, z / norm),
        omega_ib_b=(v(7) * 0.01, -v(8) * 0.01, v(9) * 0.01),
        alpha_ib_b=(v(10) * 0.1, v(11) * 0.1, -v(12) * 0.1),
        accel_bias_b=(v(13) * 1e-3, v(14) * 1e-3, v(15) * 1e-3),
        angular_accel_bias_b=(v(16) * 1e-4, -v(17) * 1e-4, v(18) * 1e-4),
        gyro_bias_b=(v(19) * 1e-5, v(20) * 1e-5, -v(21) * 1e-5),
        std=tuple(v(22 + i) * 1e-2 for i in range(N_STATES)),
        health=int(flags),
        test_ratios=TestRatios(gyro=v(40) * 0.1, gps_position=v(41) * 0.1, gps_velocity=None if seq % 3 else v(42)),
        covariance=tuple(v(50 + i) * 1e-6 for i in range(N_STATES * N_STATES)) if covariance else None,
    )


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (the kernel's choice for port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def loopback_endpoint(port: int | None = None) -> str:
    """A Zenoh endpoint ``tcp/127.0.0.1:PORT`` (a free port when ``port`` is None)."""
    return f"tcp/127.0.0.1:{free_tcp_port() if port is None else port}"


def wait_until(predicate: Callable[[], object], timeout_s: float = 5.0, interval_s: float = 0.005) -> bool:
    """Poll ``predicate`` until it is true or ``timeout_s`` passes; returns whether it became true."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        time.sleep(interval_s)
    return True
