"""DroneCAN (UAVCAN v0) driver: GNSS, IMU and node health from the nodes of a CAN bus, live or replayed.

Decoding uses the ``dronecan`` library's DSDL definitions and payload decoders; reassembly, CRC and transfer-id
checks are deterministic and count every frame (:mod:`drivers.dronecan.transfers`).

- :class:`DroneCanConfig` (with :class:`InputMap`): which messages feed which estimator input, from which nodes;
- :class:`DroneCanDecoder`: frames -> samples (``uavcan.equipment.gnss.Fix2`` -> GPS fixes,
  ``uavcan.equipment.ahrs.RawIMU`` -> angular rate and specific force, ``alphanav.ins.AngularAccelerationTriad``
  -> angular acceleration, ``uavcan.protocol.NodeStatus`` -> node health);
- :func:`open_source` (a live python-can bus), :func:`open_replay` (a ``.log``/``.asc``/``.blf`` log).
"""

from alphanav.drivers.dronecan.config import DroneCanConfig, InputMap
from alphanav.drivers.dronecan.decoder import DroneCanDecoder
from alphanav.drivers.dronecan.source import open_replay, open_source
from alphanav.drivers.dronecan.types import VENDOR_DSDL, load_types, message_type

__all__ = [
    "VENDOR_DSDL",
    "DroneCanConfig",
    "DroneCanDecoder",
    "InputMap",
    "load_types",
    "message_type",
    "open_replay",
    "open_source",
]
