"""The outputs for downstream consumers beside the native stream: the clock reference, ROS 2, MAVLink ODOMETRY.

The daemon calls :func:`clock_for` once to tell the bridge which clock the states' ``time`` is on (from the
sources' time settings, :func:`tools.daemon.config.sources`), and :func:`open_outputs` to start the outputs its
configuration enables (``[ros2]``, ``[mavlink_out]``). Each output takes states on the estimator's thread with a
decimation check and a hand-off, and does its work on its own thread, as the native publisher does.
"""

from __future__ import annotations

from collections.abc import Sequence

from alphanav.bridge.timeref import ClockReference, TimeBase

from .config import SourceInfo


def clock_for(infos: Sequence[SourceInfo], *, replay: bool = False) -> ClockReference:
    """The clock of the estimator's time base for these sources (validated: they share one base)."""
    detail = ", ".join(f"{i.name}: {i.time_setting}" for i in infos)
    if replay:
        return ClockReference(TimeBase.REPLAY, detail=f"replayed logs ({detail})")
    base = TimeBase.SENSOR if any(i.time_base == "sensor" for i in infos) else TimeBase.HOST_MONOTONIC
    return ClockReference(base, detail=detail)
