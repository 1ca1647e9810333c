"""MAVLink driver: pymavlink links and tlogs in, estimator samples out; the project dialect (alphanav.xml).

Public API (see docs/mavlink.md):

- :class:`MavlinkSource` (``poll(timeout) -> list[Sample]``, ``health() -> SourceHealth``, ``close()``): a configured
  link, reopened on failure, for a reader thread;
- :class:`MavlinkDecoder`: the same decoding without I/O (bytes in, samples out), for replay tools and benchmarks;
- the configuration dataclasses :class:`MavlinkConfig`, :class:`LinkConfig`, :class:`ImuConfig`,
  :class:`AngularAccelConfig`, :class:`AccelArrayConfig`, :class:`GpsConfig`, :class:`TimeConfig`,
  :class:`SigningConfig`;
- :class:`TlogReader`, :class:`TlogWriter` for tlog files; :func:`new_mavlink` for a sender of the dialect.

Modules: ``dialect`` (the pinned generated module), ``framing`` (robust framing), ``signing``, ``timebase``
(stream times), ``clocksync`` (sender clock offsets), ``convert`` (units, mounting), ``decoder``, ``links``,
``tlog``, ``source``.
"""

from alphanav.drivers.mavlink.config import (
    AccelArrayConfig,
    AngularAccelConfig,
    GpsConfig,
    ImuConfig,
    LinkConfig,
    MavlinkConfig,
    SigningConfig,
    TimeConfig,
)
from alphanav.drivers.mavlink.decoder import MavlinkDecoder
from alphanav.drivers.mavlink.dialect import new_mavlink
from alphanav.drivers.mavlink.source import MavlinkSource
from alphanav.drivers.mavlink.tlog import TlogReader, TlogWriter

__all__ = [
    "AccelArrayConfig",
    "AngularAccelConfig",
    "GpsConfig",
    "ImuConfig",
    "LinkConfig",
    "MavlinkConfig",
    "MavlinkDecoder",
    "MavlinkSource",
    "SigningConfig",
    "TimeConfig",
    "TlogReader",
    "TlogWriter",
    "new_mavlink",
]
