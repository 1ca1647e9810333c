"""The CAN golden files (written by tests/drivers/make_can_golden.py) and how samples are compared with them.

Kept free of heavy imports: the vcan tests load it under emulation, where every import costs seconds.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from alphanav.estimator.samples import Sample, sample_kind

DATA = Path(__file__).with_name("data")
LOG = DATA / "can_golden.log"
EXPECTED = DATA / "can_golden_expected.json"
SOURCE = "golden"


def sample_record(sample: Sample) -> dict[str, Any]:
    """A sample as a JSON-able dict (floats keep every bit through json's repr)."""
    return {"kind": sample_kind(sample), **asdict(sample)}


def records(samples: list[Sample], *, receive_time: bool = True) -> list[dict[str, Any]]:
    """Samples as the expected file holds them (tuples as lists), optionally without ``time_receive``."""
    out = json.loads(json.dumps([sample_record(s) for s in samples]))
    return out if receive_time else without_receive_time(out)


def without_receive_time(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records without ``time_receive`` (the live path's is the host's, not the log's)."""
    return [{k: v for k, v in r.items() if k != "time_receive"} for r in recs]
