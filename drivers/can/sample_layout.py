"""The IMU triad samples built at a fraction of their dataclasses' cost, for the batch replay's blocks
(:mod:`drivers.can.batch`: three samples per 1 kHz epoch).

The same device as ``estimator.state.nav_state``: a plain class with the frozen sample's slots in the same order (so
the same memory layout) is filled by ordinary slot stores, then becomes the sample by ``__class__`` assignment, which
CPython allows between classes of one layout (it checks the slots, sizes and flags, and raises otherwise). The
object is the same frozen sample (equal, same ``repr`` and hash: tests/drivers/test_can_sample_layout.py). Where
the assignment is refused, :func:`layout` gives None and the caller uses the dataclass's own constructor.
"""

from __future__ import annotations

from dataclasses import fields
from functools import cache

from alphanav.estimator.samples import AngularAcceleration, AngularRate, SpecificForce, Vector3


class _SpecificForceLayout:
    __slots__ = SpecificForce.__slots__

    def __init__(
        self, time: float, f: Vector3, time_sensor: float | None, time_receive: float, source: str, seq: int
    ) -> None:
        self.time = time
        self.f_ib_b = f
        self.time_sensor = time_sensor
        self.time_receive = time_receive
        self.source = source
        self.seq = seq


class _AngularRateLayout:
    __slots__ = AngularRate.__slots__

    def __init__(
        self, time: float, w: Vector3, time_sensor: float | None, time_receive: float, source: str, seq: int
    ) -> None:
        self.time = time
        self.omega_ib_b = w
        self.time_sensor = time_sensor
        self.time_receive = time_receive
        self.source = source
        self.seq = seq


class _AngularAccelerationLayout:
    __slots__ = AngularAcceleration.__slots__

    def __init__(
        self, time: float, a: Vector3, time_sensor: float | None, time_receive: float, source: str, seq: int
    ) -> None:
        self.time = time
        self.alpha_ib_b = a
        self.time_sensor = time_sensor
        self.time_receive = time_receive
        self.source = source
        self.seq = seq


_LAYOUTS: dict[type, type] = {
    SpecificForce: _SpecificForceLayout,
    AngularRate: _AngularRateLayout,
    AngularAcceleration: _AngularAccelerationLayout,
}


def _assignable(cls: type, lay: type) -> bool:
    names = tuple(f.name for f in fields(cls))
    if cls.__slots__ != names or lay.__slots__ != names:  # type: ignore[attr-defined]
        return False
    probe = lay(0.0, (0.0, 0.0, 0.0), None, 0.0, "", 0)
    try:
        probe.__class__ = cls
    except TypeError:  # pragma: no cover - another interpreter, or another layout
        return False
    return True


@cache
def layout(cls: type) -> type | None:
    """The layout class of the triad sample class ``cls``, filled as ``cls(time, v, time_sensor, time_receive,
    source, seq)`` and then given ``__class__ = cls``; None where that is not possible (a subclass, another
    interpreter, changed fields)."""
    lay = _LAYOUTS.get(cls)
    return lay if lay is not None and _assignable(cls, lay) else None
