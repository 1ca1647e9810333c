"""alphanav: an angular-accelerometer-aided INS (AAINS) sensor daemon: CAN and MAVLink in, Zenoh out.

One import package over the repository's folders (pyproject.toml maps them):

- alphanav.estimator: the navigation core (numpy and scipy, no I/O);
- alphanav.drivers: CAN and MAVLink in, producing the estimator's samples;
- alphanav.bridge: Zenoh out;
- alphanav.tools: the ``alphanav`` command, which wires the three together.

In the repository ``alphanav/`` holds only this file and links to those folders, so that the tests, mypy and
import-linter see the same package names as an installed copy.

``alphanav.__version__`` is the installed distribution's version (its metadata), read when first asked for:
importlib.metadata costs tens of milliseconds that ``alphanav COMMAND --help`` should not pay.
"""

from __future__ import annotations

__version__: str  # set by __getattr__ on first use


def __getattr__(name: str) -> str:
    if name == "__version__":
        from importlib import metadata  # noqa: PLC0415 (lazy: see the module docstring)

        try:
            version = metadata.version("alphanav")
        except metadata.PackageNotFoundError:  # run from a source tree that was never installed
            version = "0+unknown"
        globals()["__version__"] = version
        return version
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
