"""Where the development tools keep what they download or build once: the vcan VM's kernel and initramfs, the
arm64 root of the aarch64 check.

``--cache-dir DIR`` of the tool, else ``$ALPHANAV_CACHE_DIR``, else ``$XDG_CACHE_HOME/alphanav``, else
``~/.cache/alphanav``. Outside the repository on purpose: a clean clone (as CI makes) reuses what an earlier run
on the same machine built, and ``git clean`` never throws it away.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "ALPHANAV_CACHE_DIR"


def cache_dir(override: str | os.PathLike[str] | None = None) -> Path:
    """The cache root (see the module docstring); not created here."""
    if override:
        return Path(override).expanduser().resolve()
    if os.environ.get(ENV):
        return Path(os.environ[ENV]).expanduser().resolve()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return (base / "alphanav").resolve()
