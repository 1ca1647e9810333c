"""The alphanav daemon: configuration, the real-time pipeline, systemd integration, the built-in demo."""

from pathlib import Path

#: Where ``alphanav run`` looks for its configuration when no ``--config`` is given (here, not in ``config``, so
#: that ``alphanav run --help`` names it without importing the drivers).
DEFAULT_CONFIG_PATH = Path("/etc/alphanav/alphanav.toml")
