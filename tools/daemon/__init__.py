"""The alphanav daemon: configuration, the real-time pipeline, systemd integration, the built-in demo."""

from pathlib import Path

#: Where ``alphanav run`` looks for its configuration when no ``--config`` is given (here, not in ``config``, so
#: that ``alphanav run --help`` names it without importing the drivers).
DEFAULT_CONFIG_PATH = Path("/etc/alphanav/alphanav.toml")

#: The built-in demo's variants (``alphanav run --demo [VARIANT]``): where its GPS comes from, MAVLink HIL_GPS over
#: UDP or a DroneCAN node on the IMU's CAN bus; the first is the default (here for the same reason).
DEMO_VARIANTS = ("mavlink-gps", "dronecan-gps")
