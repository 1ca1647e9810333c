"""alphanav: an angular-accelerometer-aided INS (AAINS) sensor daemon: CAN and MAVLink in, Zenoh out.

One import package over the repository's folders (``pyproject.toml`` maps them):

- :mod:`alphanav.estimator`: the navigation core (numpy and scipy, no I/O);
- :mod:`alphanav.drivers`: CAN and MAVLink in, producing the estimator's samples;
- :mod:`alphanav.bridge`: Zenoh out;
- :mod:`alphanav.tools`: the ``alphanav`` command, which wires the three together.

In the repository ``alphanav/`` holds only this file and links to those folders, so that the tests, mypy and
import-linter see the same package names as an installed copy.
"""

from __future__ import annotations

from importlib import metadata

try:
    __version__ = metadata.version("alphanav")
except metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"
