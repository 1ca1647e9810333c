"""The configured sources as the pipeline sees them: one object per source, live or replayed, with one set of
counters whatever the driver.

Live: :class:`drivers.can.CanSource` (a python-can bus, decoded by its DBC or as DroneCAN:
:func:`drivers.dronecan.open_source`) or :class:`drivers.mavlink.MavlinkSource` (a link).
Replay: :class:`drivers.can.CanReplay` on a ``.log``/``.asc``/``.blf`` file (DBC or DroneCAN), or a MavlinkSource
on a ``.tlog``
(as fast as the decoder goes). Every driver implements :class:`drivers.base.Driver`: ``poll(timeout) ->
list[Sample]``, ``health() -> SourceHealth`` and ``close()``; :meth:`Source.counters` gives its flat counters
for the status reply, and :meth:`Source.state` its :class:`~drivers.base.LinkState` word for logs and the screen.

Drivers are imported when a source of their kind is opened, so a CAN-only daemon never imports pymavlink.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from alphanav.drivers.base import Driver, SourceHealth
from alphanav.estimator.samples import Sample

from .config import SourceInfo


class Source:
    """One configured source and its driver."""

    def __init__(self, info: SourceInfo, driver: Driver, *, replay: bool = False) -> None:
        self.info = info
        self.name = info.name
        self.driver = driver
        #: Reads a recorded log (never opens a bus or link).
        self.replay = replay

    def poll(self, timeout: float) -> list[Sample]:
        """Samples of what arrived within ``timeout`` s (a replay: the next records, at once)."""
        return self.driver.poll(timeout)

    @property
    def ended(self) -> bool:
        """A replayed log has been read to its end (never for a live source)."""
        return self.driver.health().finished

    def health(self) -> SourceHealth:
        return self.driver.health()

    def counters(self, health: SourceHealth | None = None) -> dict[str, int]:
        """The driver's counts, flat: frames, rejections and ignored input by reason, link events."""
        return (self.health() if health is None else health).counters()

    def state(self, health: SourceHealth | None = None) -> str:
        """The link state's word: ``up``, ``down``, ``stalled``, ``opening``, ``replay``, ``ended`` or ``closed``."""
        return (self.health() if health is None else health).link.value

    def kernel_dropped(self) -> int:
        """Frames the kernel dropped for this source so far (its socket's receive buffer was full); 0 for a driver
        without a kernel socket count (cheap: the readers ask after every poll)."""
        return int(getattr(self.driver, "kernel_dropped", 0))

    def last_error(self, health: SourceHealth | None = None) -> str:
        return (self.health() if health is None else health).last_error

    def close(self) -> None:
        self.driver.close()


def open_live(info: SourceInfo) -> Source:
    """Open the bus or link of a configured source (never raises for a bus or link that is down: it retries)."""
    cfg = info.config
    if info.protocol == "dronecan":
        from alphanav.drivers.dronecan.config import DroneCanConfig
        from alphanav.drivers.dronecan.source import open_source

        assert isinstance(cfg, DroneCanConfig)
        return Source(info, open_source(cfg))
    if info.type == "can":
        from alphanav.drivers.can.config import CanConfig
        from alphanav.drivers.can.source import CanSource

        assert isinstance(cfg, CanConfig)
        return Source(info, CanSource(cfg))
    from alphanav.drivers.mavlink.config import MavlinkConfig
    from alphanav.drivers.mavlink.source import MavlinkSource

    assert isinstance(cfg, MavlinkConfig)
    return Source(info, MavlinkSource(cfg))


def open_replay(info: SourceInfo, path: Path | str, *, batch: bool = False) -> Source:
    """A configured source reading a recorded log instead of its bus or link.

    ``batch``: a CAN source's log is read by :class:`~drivers.can.batch.BatchCanReplay` (candump ``.log``) or
    :class:`~drivers.can.batch.BatchLogReplay` (``.asc``, ``.blf``): blocks decoded and assembled as arrays where
    every check passes, the per-frame path elsewhere, the same samples and counts; a tlog by
    :class:`~drivers.mavlink.tlog_batch.BatchTlogLink` (runs of records, the ignored messages counted in bulk).
    DroneCAN logs as without it.

    Raises
    ------
    drivers.base.DriverError
        The file cannot be opened or is not a log of that kind.
    """
    if info.protocol == "dronecan":
        from alphanav.drivers.dronecan.config import DroneCanConfig
        from alphanav.drivers.dronecan.source import open_replay as open_dronecan_replay

        assert isinstance(info.config, DroneCanConfig)
        return Source(info, open_dronecan_replay(path, info.config))
    if info.type == "can":
        from alphanav.drivers.can.config import CanConfig
        from alphanav.drivers.can.replay import CanReplay

        cfg = info.config
        assert isinstance(cfg, CanConfig)
        # the frames a live bus with kernel filters would never deliver are skipped, not rejected
        suffix = Path(path).suffix.lower()
        if batch and suffix == ".log":
            from alphanav.drivers.can.batch import BatchCanReplay

            driver: CanReplay = BatchCanReplay(path, cfg, mapped_only=cfg.bus.kernel_filters)
        elif batch and suffix in (".asc", ".blf"):
            from alphanav.drivers.can.batch import BatchLogReplay

            driver = BatchLogReplay(path, cfg, mapped_only=cfg.bus.kernel_filters)
        else:
            driver = CanReplay(path, cfg, pace="fast", mapped_only=cfg.bus.kernel_filters)
        return Source(info, driver, replay=True)
    from alphanav.drivers.base import DriverError
    from alphanav.drivers.mavlink.config import MavlinkConfig
    from alphanav.drivers.mavlink.source import MavlinkSource

    cfg = info.config
    assert isinstance(cfg, MavlinkConfig)
    if not str(path).lower().endswith(".tlog"):
        raise DriverError(f"{path}: a MAVLink replay reads a .tlog file")
    if not Path(path).is_file():
        raise DriverError(f"cannot open MAVLink log {path}: no such file")
    link = dataclasses.replace(cfg.link, url=str(path), replay_speed=0.0)
    if batch:  # runs of records scanned at once, the ignored messages counted in bulk
        from alphanav.drivers.mavlink.tlog_batch import BatchTlogLink

        return Source(info, MavlinkSource(dataclasses.replace(cfg, link=link), link_opener=BatchTlogLink), replay=True)
    return Source(info, MavlinkSource(dataclasses.replace(cfg, link=link)), replay=True)
