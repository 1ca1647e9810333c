"""CAN driver: python-can buses, the shipped DBC (alphanav.dbc) decoded through cantools, log replay.

- :class:`CanConfig` (with :class:`SignalMap`, :class:`TriadMap`, :class:`GpsMap`, :class:`ArrayMap`,
  :class:`SignalRef`, :class:`BusConfig`): what to read and how; :data:`ALPHANAV_SIGNALS` maps the shipped
  :data:`DEFAULT_DBC`, :data:`ALPHANAV_FD_SIGNALS` its CAN FD variant (one frame per IMU epoch),
  :func:`alphanav_array_map` its accelerometer-array layout (GFINS).
- :class:`CanDecoder`: frames -> samples, with every bad frame a counted rejection (:data:`REASONS`).
- :class:`CanSource`: a live bus (any python-can interface) with ``poll``/``health``/``close``, reopened on failure.
- :class:`CanReplay`: a ``.log``/``.asc``/``.blf`` log through the same decoder.
"""

from alphanav.drivers.can.config import (
    ALPHANAV_FD_SIGNALS,
    ALPHANAV_SIGNALS,
    DEFAULT_DBC,
    ArrayMap,
    BusConfig,
    CanConfig,
    GpsMap,
    SignalMap,
    SignalRef,
    TriadMap,
    alphanav_array_map,
)
from alphanav.drivers.can.decoder import CanDecoder, load_dbc
from alphanav.drivers.can.reasons import REASONS
from alphanav.drivers.can.replay import CanReplay
from alphanav.drivers.can.source import CanSource, open_bus

__all__ = [
    "ALPHANAV_FD_SIGNALS",
    "ALPHANAV_SIGNALS",
    "DEFAULT_DBC",
    "REASONS",
    "ArrayMap",
    "BusConfig",
    "CanConfig",
    "CanDecoder",
    "CanReplay",
    "CanSource",
    "GpsMap",
    "SignalMap",
    "SignalRef",
    "TriadMap",
    "alphanav_array_map",
    "load_dbc",
    "open_bus",
]
