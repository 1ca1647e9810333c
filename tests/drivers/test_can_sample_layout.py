"""drivers.can.sample_layout: the triad samples built through their layout class are the frozen samples the
dataclasses build (equal, the same repr and hash, frozen, of the class itself)."""

from __future__ import annotations

import dataclasses

import pytest

from alphanav.drivers.can.sample_layout import layout
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, SpecificForce


@pytest.mark.parametrize("cls", [SpecificForce, AngularRate, AngularAcceleration])
@pytest.mark.parametrize("time_sensor", [None, 12.5])
def test_layout_builds_the_dataclass_sample(cls: type, time_sensor: float | None) -> None:
    lay = layout(cls)
    assert lay is not None
    args = (1.25, (0.1, -2.0, 9.81), time_sensor, 3.5, "imu", 42)
    made = lay(*args)
    made.__class__ = cls
    ref = cls(*args)
    assert type(made) is cls and made == ref and repr(made) == repr(ref) and hash(made) == hash(ref)
    assert dataclasses.astuple(made) == dataclasses.astuple(ref)
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.time = 2.0


def test_no_layout_for_other_classes() -> None:
    assert layout(GpsFix) is None
