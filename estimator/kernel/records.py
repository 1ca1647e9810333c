"""Fast construction of the frozen records the kernel path hands out per update: ``UpdateResult`` and
``Measurement`` (frozen slots dataclasses, whose ``__init__`` sets every field through ``object.__setattr__``: about
0.9 us each, two of each per GPS fix). As :func:`alphanav.estimator.state.nav_state` does for NavState, an instance
of a plain class with the same slots in the same order is filled by ordinary slot stores and becomes the dataclass by
``__class__`` assignment, which CPython allows between classes of one layout (it raises otherwise: then the
dataclass's own constructor is used). The objects are the dataclasses' own (tests/estimator/test_kernel_records.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from typing import Any

from ..kalman import UpdateResult
from ..measurements import Measurement


class _UpdateResultLayout:
    __slots__ = UpdateResult.__slots__

    def __init__(self, accepted: bool, test_ratio: float, nis: float, dx: Any, S: Any) -> None:
        self.accepted = accepted
        self.test_ratio = test_ratio
        self.nis = nis
        self.dx = dx
        self.S = S


class _MeasurementLayout:
    __slots__ = Measurement.__slots__

    def __init__(self, name: str, z: Any, H: Any, R: Any, select: slice | None) -> None:
        self.name = name
        self.z = z
        self.H = H
        self.R = R
        self.select = select


def _update_result_by_layout(accepted: bool, test_ratio: float, nis: float, dx: Any, S: Any) -> UpdateResult:
    r = _UpdateResultLayout(accepted, test_ratio, nis, dx, S)
    r.__class__ = UpdateResult  # type: ignore[assignment]
    return r  # type: ignore[return-value]


def _measurement_by_layout(name: str, z: Any, H: Any, R: Any, select: slice | None = None) -> Measurement:
    m = _MeasurementLayout(name, z, H, R, select)
    m.__class__ = Measurement  # type: ignore[assignment]
    return m  # type: ignore[return-value]


def _assignable(cls: type, layout: type) -> bool:
    if getattr(cls, "__slots__", None) != tuple(f.name for f in fields(cls)):  # pragma: no cover - a field added
        return False
    probe = layout(*([None] * len(fields(cls))))
    try:
        probe.__class__ = cls
    except TypeError:  # pragma: no cover - another interpreter, or another layout
        return False
    return True


#: ``UpdateResult(accepted, test_ratio, nis, dx, S)``, every field given, in field order.
update_result: Callable[[bool, float, float, Any, Any], UpdateResult] = (
    _update_result_by_layout if _assignable(UpdateResult, _UpdateResultLayout) else UpdateResult
)
#: ``Measurement(name, z, H, R[, select])``.
measurement: Callable[..., Measurement] = (
    _measurement_by_layout if _assignable(Measurement, _MeasurementLayout) else Measurement
)
