"""docs/configuration.md lists every key of the configuration's dataclasses, and no key they do not have."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from alphanav.bridge.publisher import PublisherConfig
from alphanav.bridge.session import SessionConfig
from alphanav.drivers.can import config as can
from alphanav.drivers.dronecan import config as dronecan
from alphanav.drivers.mavlink import config as mav
from alphanav.estimator import config as est
from alphanav.tools.daemon.config import LogConfig, PipelineConfig, RealtimeConfig

DOC = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"

#: Section heading of docs/configuration.md -> the dataclasses whose keys it lists (and keys of the daemon's own).
SECTIONS: dict[str, tuple[tuple[type, ...], frozenset[str]]] = {
    "[[can]]": ((can.CanConfig,), frozenset({"read", "protocol"})),
    '[[can]] (protocol = "dronecan")': ((dronecan.DroneCanConfig, dronecan.InputMap), frozenset({"read", "protocol"})),
    "[can.bus]": ((can.BusConfig,), frozenset()),
    "[can.signals.<kind>]": ((can.SignalRef, can.TriadMap, can.GpsMap, can.ArrayMap), frozenset()),
    "[[mavlink]]": (
        (
            mav.MavlinkConfig,
            mav.LinkConfig,
            mav.ImuConfig,
            mav.AngularAccelConfig,
            mav.GpsConfig,
            mav.AccelArrayConfig,
            mav.TimeConfig,
            mav.SigningConfig,
        ),
        frozenset(),
    ),
    "[estimator]": (
        (
            est.EstimatorConfig,
            est.NoiseConfig,
            est.InitConfig,
            est.GateConfig,
            est.TimingConfig,
            est.CovarianceConfig,
            est.LimitsConfig,
            est.RecoveryConfig,
            est.ArrayConfig,
        ),
        frozenset(),
    ),
    "[zenoh]": ((SessionConfig,), frozenset()),
    "[output]": ((PublisherConfig,), frozenset()),
    "[pipeline]": ((PipelineConfig,), frozenset()),
    "[realtime]": ((RealtimeConfig,), frozenset()),
    "[log]": ((LogConfig,), frozenset()),
}


def _sections() -> dict[str, set[str]]:
    """Heading -> the backticked names in the first cell of its table rows."""
    out: dict[str, set[str]] = {}
    current = None
    for line in DOC.read_text().splitlines():
        heading = re.fullmatch(r"### `(.+)`", line)
        if heading:
            current = heading.group(1)
            out[current] = set()
        elif line.startswith("## "):
            current = None
        elif current is not None and line.startswith("| `"):
            out[current] |= set(re.findall(r"`([^`]+)`", line.split(" | ")[0]))
    return out


def test_every_section_is_there() -> None:
    assert set(SECTIONS) <= set(_sections())


@pytest.mark.parametrize("heading", sorted(SECTIONS))
def test_a_section_lists_exactly_the_keys_of_its_dataclasses(heading: str) -> None:
    classes, own = SECTIONS[heading]
    keys = {f.name for cls in classes for f in dataclasses.fields(cls) if f.init} | own
    documented = _sections()[heading]
    assert keys - documented == set(), f"{heading}: keys the code has and the document does not"
    assert documented - keys == set(), f"{heading}: keys the document has and the code does not"
