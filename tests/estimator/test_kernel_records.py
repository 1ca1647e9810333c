"""The kernel path's fast record construction gives the dataclasses' own objects."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from alphanav.estimator.kalman import UpdateResult
from alphanav.estimator.kernel import records
from alphanav.estimator.measurements import Measurement


@pytest.mark.parametrize("make", [records.update_result, records._update_result_by_layout])
def test_update_result_is_the_dataclass(make: object) -> None:
    dx, S = np.arange(18.0), np.eye(3)
    fast, ref = make(True, 0.25, 0.75, dx, S), UpdateResult(True, 0.25, 0.75, dx, S)  # type: ignore[operator]
    assert type(fast) is UpdateResult
    for f in dataclasses.fields(UpdateResult):
        assert getattr(fast, f.name) is getattr(ref, f.name), f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.accepted = False


@pytest.mark.parametrize("make", [records.measurement, records._measurement_by_layout])
def test_measurement_is_the_dataclass(make: object) -> None:
    z, H, R = np.zeros(3), np.zeros((3, 18)), np.eye(3)
    fast, ref = make("gps_position", z, H, R), Measurement("gps_position", z, H, R)  # type: ignore[operator]
    assert type(fast) is Measurement and fast.select is None
    for f in dataclasses.fields(Measurement):
        assert getattr(fast, f.name) is getattr(ref, f.name), f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.name = "x"
