"""The estimator's fast NavState construction gives the dataclass's own object."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pytest

from alphanav.estimator import state
from alphanav.estimator.state import Mode, NavState, TestRatios, nav_state


def _values() -> tuple[object, ...]:
    """Every field its own value (so that a field set from the wrong argument shows)."""
    v = iter(range(1, 1000))
    vec = lambda: (float(next(v)), float(next(v)), float(next(v)))  # noqa: E731
    return (
        float(next(v)), next(v), Mode.AAINS, float(next(v)), float(next(v)), float(next(v)), vec(),
        (float(next(v)), *vec()), vec(), vec(), vec(), vec(), vec(), tuple(float(next(v)) for _ in range(18)),
        next(v), TestRatios(float(next(v)), None, float(next(v))), tuple(float(next(v)) for _ in range(324)), vec(),
    )  # fmt: skip


@pytest.mark.parametrize("make", [nav_state, state._nav_state_by_layout, state._nav_state_by_setters])
def test_nav_state_equals_the_dataclass_construction(make: Callable[..., NavState]) -> None:
    """Both constructions (the layout twin and the slots' setters, its fallback) give the dataclass's object."""
    values = _values()
    assert len(values) == len(dataclasses.fields(NavState))
    fast, ref = make(*values), NavState(*values)
    assert type(fast) is NavState
    assert fast == ref and hash(fast) == hash(ref)
    for f in dataclasses.fields(NavState):
        assert getattr(fast, f.name) is getattr(ref, f.name), f.name
    assert dataclasses.replace(fast, health=7).health == 7


def test_nav_state_is_frozen() -> None:
    s = nav_state(*_values())  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.lat = 0.0  # type: ignore[misc]


@pytest.mark.parametrize("make", [state.test_ratios, state._test_ratios_by_layout])
def test_test_ratios_equals_the_dataclass_construction(make: Callable[..., TestRatios]) -> None:
    fast, ref = make(0.5, None, 2.0), TestRatios(0.5, None, 2.0)
    assert type(fast) is TestRatios and fast == ref and hash(fast) == hash(ref)
    assert (fast.gyro, fast.gps_position, fast.gps_velocity) == (0.5, None, 2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.gyro = 1.0  # type: ignore[misc]
