"""The outputs for downstream consumers beside the native stream: the clock reference, ROS 2, MAVLink ODOMETRY.

The daemon calls :func:`clock_for` once to tell the bridge which clock the states' ``time`` is on (from the
sources' time settings, :func:`tools.daemon.config.sources`), and :func:`open_outputs` to start the outputs its
configuration enables (``[ros2]``, ``[mavlink_out]``). Each output takes states on the estimator's thread with a
decimation check and a hand-off, and does its work on its own thread, as the native publisher does.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from alphanav.bridge.timeref import ClockReference, TimeBase
from alphanav.estimator.state import NavState

from .config import DaemonConfig, SourceInfo


def clock_for(infos: Sequence[SourceInfo], *, replay: bool = False) -> ClockReference:
    """The clock of the estimator's time base for these sources (validated: they share one base)."""
    detail = ", ".join(f"{i.name}: {i.time_setting}" for i in infos)
    if replay:
        return ClockReference(TimeBase.REPLAY, detail=f"replayed logs ({detail})")
    base = TimeBase.SENSOR if any(i.time_base == "sensor" for i in infos) else TimeBase.HOST_MONOTONIC
    return ClockReference(base, detail=detail)


def _host_time_of(clock: ClockReference) -> Callable[[NavState, float | None], float | None]:
    """A state's time of validity on this host's monotonic clock, through ``clock``'s mapping (None: none)."""
    if clock.base is TimeBase.HOST_MONOTONIC:
        return lambda state, _t_recv: state.time

    def host_time(state: NavState, t_recv: float | None) -> float | None:
        unix = clock.to_unix(state.time, t_recv)
        return None if unix is None else unix - (time.time() - time.monotonic())

    return host_time


def _autopilot_time_of(
    output: Any, host_time: Callable[[NavState, float | None], float | None]
) -> Callable[[NavState, float | None], float | None]:
    """A state's time on the autopilot's clock, through the MAVLink output's TIMESYNC offset (None before one)."""

    def autopilot_time(state: NavState, t_recv: float | None) -> float | None:
        offset = output.autopilot_offset_s
        host = host_time(state, t_recv)
        return None if offset is None or host is None else host - offset

    return autopilot_time


class Outputs:
    """The consumer outputs of one run (ROS 2, MAVLink ODOMETRY), fed by the daemon's emit, closed at stop.

    The ROS 2 output lives in the bridge and the ODOMETRY output in the MAVLink driver; only here (tools/) are
    both known.

    Parameters
    ----------
    config : DaemonConfig
    native_session : zenoh.Session or None
        The native publisher's session (``[ros2] session = "shared"`` uses it).
    clock : ClockReference
    """

    def __init__(self, config: DaemonConfig, native_session: Any, clock: ClockReference) -> None:
        self._publishers: list[tuple[str, Any]] = []
        self._sessions: list[Any] = []
        try:
            autopilot_time = None
            if config.mavlink_out.enabled:
                from alphanav.drivers.mavlink.odometry import OdometryOutput

                mapping = ClockReference(clock.base, detail=clock.detail)  # its own: used on its own thread
                host_time = _host_time_of(mapping)
                output = OdometryOutput(config.mavlink_out, host_time=host_time)
                self._publishers.append(("mavlink_out", output))
                autopilot_time = _autopilot_time_of(output, _host_time_of(ClockReference(clock.base)))
            ros = config.ros2
            if ros.enabled:
                from alphanav.bridge.ros2.publisher import RosPublisher
                from alphanav.bridge.session import open_session

                if ros.session == "shared":
                    session = native_session
                else:
                    session = open_session(ros.zenoh)
                    self._sessions.append(session)
                vehicle = config.output.vehicle
                ros_pub = RosPublisher(session, ros, clock=clock, hardware_id=vehicle, autopilot_time=autopilot_time)
                self._publishers.append(("ros2", ros_pub))
        except BaseException:
            self.close()
            raise

    @property
    def names(self) -> list[str]:
        """The outputs running."""
        return [name for name, _ in self._publishers]

    def publish(self, state: NavState, t_recv_mono: float | None) -> None:
        """Hand ``state`` to every output (each returns at once)."""
        for _, pub in self._publishers:
            pub.publish(state, t_recv_mono)

    def counters(self) -> dict[str, dict[str, int]]:
        """Counters of every output, by name (for the status reply and the final log)."""
        return {name: pub.counters() for name, pub in self._publishers}

    def close(self) -> None:
        """Publish what is queued, undeclare, close the sessions opened here. Idempotent."""
        while self._publishers:
            self._publishers.pop()[1].close()
        while self._sessions:
            self._sessions.pop().close()
