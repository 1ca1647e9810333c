"""A DroneCAN bus, live or replayed: the DBC driver's bus source and log replay around a :class:`DroneCanDecoder`.

The bus handling (python-can with ``ignore_config=True``, kernel receive filters, receive times on the monotonic
clock, reopening with backoff, bus-off from error frames) and the log formats (candump ``.log``, ``.asc``,
``.blf``) are the DBC driver's own (:class:`~drivers.can.source.CanSource`, :class:`~drivers.can.replay.CanReplay`):
only the decoder differs. The source is passive: it never transmits.
"""

from __future__ import annotations

import time
from pathlib import Path

from alphanav.drivers.can.replay import CanReplay
from alphanav.drivers.can.source import BusFactory, CanSource, open_bus

from .config import DroneCanConfig
from .decoder import DroneCanDecoder


def _socketcan_errors(config: DroneCanConfig) -> bool:
    bus = config.bus
    return bus.error_frames == "socketcan" or (bus.error_frames == "auto" and bus.interface == "socketcan")


def open_source(config: DroneCanConfig, *, bus_factory: BusFactory = open_bus, max_batch: int = 2000) -> CanSource:
    """The live bus of ``config`` (``poll``/``health``/``close``; never raises for a bus that is down).

    Raises
    ------
    ValueError
        A configuration error (an unknown message type, an interface python-can does not know).
    """
    decoder = DroneCanDecoder(config, decode_error_frames=_socketcan_errors(config), clock=time.monotonic)
    return CanSource(config, decoder=decoder, bus_factory=bus_factory, max_batch=max_batch)


def open_replay(
    path: str | Path, config: DroneCanConfig, *, pace: str = "fast", channel: str | None = None
) -> CanReplay:
    """A recorded log of the bus, through the same decoder (silence judged on the log's own times).

    Raises
    ------
    drivers.base.DriverError
        The file cannot be opened or is not a CAN log python-can reads.
    """
    return CanReplay(path, config, pace=pace, channel=channel, decoder=DroneCanDecoder(config))
