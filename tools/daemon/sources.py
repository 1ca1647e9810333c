"""The configured sources as the pipeline sees them: one object per source, live or replayed, with one set of
counters whatever the driver.

Live: :class:`drivers.can.CanSource` (a python-can bus, decoded by its DBC or as DroneCAN:
:func:`drivers.dronecan.open_source`) or :class:`drivers.mavlink.MavlinkSource` (a link).
Replay: :class:`drivers.can.CanReplay` on a ``.log``/``.asc``/``.blf`` file (DBC or DroneCAN), or a MavlinkSource
on a ``.tlog`` (as fast as the decoder goes). Every driver has ``poll(timeout) -> list[Sample]``, ``health() ->
dict`` and ``close()``; :meth:`Source.counters` flattens the health of either kind into ``{"frames": .., "rejected": ..,
"rejected.<reason>": .., ...}`` for the status reply, and :meth:`Source.state` gives one word for the screen.

Drivers are imported when a source of their kind is opened, so a CAN-only daemon never imports pymavlink.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Protocol

from alphanav.estimator.samples import Sample

from .config import SourceInfo


class Driver(Protocol):
    def poll(self, timeout: float) -> list[Sample]: ...

    def health(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class Source:
    """One configured source and its driver."""

    def __init__(self, info: SourceInfo, driver: Any, *, replay: bool) -> None:
        self.info = info
        self.name = info.name
        self.driver = driver
        self.replay = replay

    def poll(self, timeout: float) -> list[Sample]:
        """Samples of what arrived within ``timeout`` s (a replay: the next records, at once)."""
        samples: list[Sample] = self.driver.poll(timeout)
        return samples

    @property
    def ended(self) -> bool:
        """A replayed log has been read to its end (never for a live source)."""
        if not self.replay:
            return False
        return bool(getattr(self.driver, "finished", False) or getattr(self.driver, "ended", False))

    def health(self) -> dict[str, Any]:
        health: dict[str, Any] = self.driver.health()
        return health

    def counters(self, health: dict[str, Any] | None = None) -> dict[str, int]:
        """The driver's counts, flat: frames, rejections and ignored messages by reason, link or bus events."""
        h = self.health() if health is None else health
        out: dict[str, int] = {"frames": int(h.get("frames", 0))}
        if self.info.type == "can":
            rejections: dict[str, int] = h.get("rejections", {})
            out["rejected"] = int(h.get("rejected", 0))
            if self.info.protocol == "dronecan":
                out["ignored"] = int(h.get("ignored_total", 0))
                out.update({f"ignored.{k}": int(v) for k, v in h.get("ignored", {}).items()})
                out["frames_pending"] = int(h.get("frames_pending", 0))
                out.update({f"dronecan.{k}": int(v) for k, v in h.get("events", {}).items()})
            else:
                out["lost_epochs"] = sum(int(g.get("lost_epochs", 0)) for g in h.get("groups", {}).values())
            replay = h.get("replay")
            if isinstance(replay, dict) and replay.get("filtered_frames"):
                out["filtered_frames"] = int(replay["filtered_frames"])
            bus = h.get("bus")
            if isinstance(bus, dict):
                out["bus_opens"], out["bus_failures"] = int(bus["opens"]), int(bus["failures"])
        else:
            rejections = h.get("rejected", {})
            out["rejected"] = int(h.get("rejected_total", 0))
            out["ignored"] = int(h.get("ignored_total", 0))
            out.update({f"ignored.{k}": int(v) for k, v in h.get("ignored", {}).items()})
            link = h.get("link", {})
            out["link_failures"], out["link_stalls"] = int(link.get("failures", 0)), int(link.get("stalls", 0))
        out.update({f"rejected.{k}": int(v) for k, v in rejections.items()})
        return out

    def state(self, health: dict[str, Any] | None = None) -> str:
        """``up``, ``down``, ``stalled``, ``reopening``, ``replay``, ``ended`` or ``closed``."""
        h = self.health() if health is None else health
        if self.replay:
            return "ended" if self.ended else "replay"
        if self.info.type == "can":
            return str(h.get("bus", {}).get("state", "up"))
        link = h.get("link", {})
        if link.get("stalled"):
            return "stalled"
        state = str(link.get("state", "open"))
        return "up" if state == "open" else state

    def last_error(self, health: dict[str, Any] | None = None) -> str:
        h = self.health() if health is None else health
        part = h.get("bus") if self.info.type == "can" else h.get("link")
        return str(part.get("last_error", "")) if isinstance(part, dict) else ""

    def close(self) -> None:
        self.driver.close()


def open_live(info: SourceInfo) -> Source:
    """Open the bus or link of a configured source (never raises for a bus or link that is down: it retries)."""
    if info.protocol == "dronecan":
        from alphanav.drivers.dronecan.config import DroneCanConfig
        from alphanav.drivers.dronecan.source import open_source

        assert isinstance(info.config, DroneCanConfig)
        return Source(info, open_source(info.config), replay=False)
    if info.type == "can":
        from alphanav.drivers.can.source import CanSource

        return Source(info, CanSource(info.config), replay=False)  # type: ignore[arg-type]
    from alphanav.drivers.mavlink.source import MavlinkSource

    return Source(info, MavlinkSource(info.config), replay=False)  # type: ignore[arg-type]


def open_replay(info: SourceInfo, path: Path | str) -> Source:
    """A configured source reading a recorded log instead of its bus or link.

    Raises
    ------
    drivers.base.DriverError
        The file cannot be opened or is not a log of that kind.
    """
    if info.protocol == "dronecan":
        from alphanav.drivers.dronecan.config import DroneCanConfig
        from alphanav.drivers.dronecan.source import open_replay as open_dronecan_replay

        assert isinstance(info.config, DroneCanConfig)
        return Source(info, open_dronecan_replay(path, info.config), replay=True)
    if info.type == "can":
        from alphanav.drivers.can.config import CanConfig
        from alphanav.drivers.can.replay import CanReplay

        cfg = info.config
        assert isinstance(cfg, CanConfig)
        # the frames a live bus with kernel filters would never deliver are skipped, not rejected
        return Source(info, CanReplay(path, cfg, pace="fast", mapped_only=cfg.bus.kernel_filters), replay=True)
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
    return Source(info, MavlinkSource(dataclasses.replace(cfg, link=link)), replay=True)
