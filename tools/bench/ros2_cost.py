"""The cost of the ROS 2 output per state, on the publishing thread: conversion and CDR serialization.

``python -m alphanav.tools.bench.ros2_cost [--states N] [--repeats R]``

Per Odometry message (the target, DESIGN.md / issue 12: <= 50 us): the frame conversion shared by every message of
a state (:class:`bridge.ros2.messages.Prepared`: ENU position, FLU/ENU quaternion, rotated pose and twist
covariances) plus the precompiled CDR layout; with and without the full 18x18 covariance. For comparison, the same
Odometry built as rosbags message objects and serialized by rosbags (the reference the layout is checked against),
and the whole set of four fixed-layout messages of one state. Medians over the states of the median repeat, in us.
The estimator thread's share is measured too: :meth:`bridge.ros2.publisher.RosPublisher.publish` with the five
default topics on a Zenoh session without peers (the rate checks and the hand-off; the conversion runs on the
output's thread meanwhile), per state of a 1 kHz stream. The put itself costs what the native stream's does
(:mod:`tools.bench.zenoh_latency`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

from alphanav.bridge.ros2.messages import ACCEL, IMU, NAVSATFIX, ODOMETRY, FrameIds, RosMessages
from alphanav.bridge.testing import distinct_nav_state
from alphanav.estimator.state import NavState


def _median_us(fn: Callable[[NavState], object], states: list[NavState], repeats: int) -> float:
    per_repeat = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        samples = []
        for s in states:
            t0 = clock()
            fn(s)
            samples.append(clock() - t0)
        per_repeat.append(statistics.median(samples) / 1e3)
    return statistics.median(per_repeat)


def bench_ros2(*, n_states: int = 20_000, repeats: int = 3) -> dict[str, Any]:
    """Medians per state, us (see the module docstring)."""
    m = RosMessages(FrameIds())
    t = 1767225600.0
    out: dict[str, Any] = {"states": n_states, "repeats": repeats}
    for cov in (True, False):
        states = [distinct_nav_state(i, covariance=cov) for i in range(n_states)]
        m.prepare(states[0])  # fixes the origin
        tag = "full_covariance" if cov else "std_only"

        def odometry(s: NavState) -> bytes:
            return m.odometry(m.prepare(s), t)

        def all_four(s: NavState) -> None:
            p = m.prepare(s)
            m.odometry(p, t), m.imu(p, t), m.navsatfix(p, t), m.accel(p, t)

        def rosbags_odometry(s: NavState) -> bytes:
            return bytes(m.store.serialize_cdr(m.reference(ODOMETRY, m.prepare(s), t), ODOMETRY))

        out[f"odometry_us/{tag}"] = _median_us(odometry, states, repeats)
        out[f"four_messages_us/{tag}"] = _median_us(all_four, states, repeats)
        out[f"rosbags_odometry_us/{tag}"] = _median_us(rosbags_odometry, states[: max(1, n_states // 4)], repeats)
    out["message_types"] = [ODOMETRY, IMU, NAVSATFIX, ACCEL]
    out["publish_handoff_us"] = _handoff_us(n_states, repeats)
    return out


def _handoff_us(n_states: int, repeats: int) -> float:
    from alphanav.bridge.ros2.publisher import RosConfig, RosPublisher
    from alphanav.bridge.session import SessionConfig, open_session

    states = [distinct_nav_state(i, covariance=True) for i in range(n_states)]
    with (
        open_session(SessionConfig(mode="peer", listen=(), connect=(), multicast_scouting=False)) as session,
        RosPublisher(session, RosConfig(enabled=True, session="shared", queue_depth=n_states + 1)) as pub,
    ):
        medians = []
        for _ in range(repeats):
            medians.append(_median_us(pub.publish, states, 1))
            pub.flush(60.0)
        return statistics.median(medians)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--states", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(json.dumps(bench_ros2(n_states=args.states, repeats=args.repeats), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
