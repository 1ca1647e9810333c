"""The domain of a numeric setting (finite, sign, range, unit), declared once on its dataclass field and checked
by one helper that every configuration dataclass shares.

A field declares its domain with :func:`setting`::

    @dataclass(frozen=True, slots=True)
    class TimingConfig:
        max_step_s: float = setting(0.1, above(0.0, "s"))

        def __post_init__(self) -> None:
            check_domains(self)

:func:`check_domains` raises one ``ValueError`` listing every field of the object outside its domain. The
configuration loader defers the check (:func:`deferred`) while it builds each table, then asks
:func:`domain_errors` to report every such field of a file at once, each with its key path and line. Every
domain also requires a finite value: NaN and infinities are never a setting.

This module lives in the estimator package because the layer rules let every part (drivers, bridge, tools)
import the estimator, and nothing else is shared by all of them; it is plain Python.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

_DEFERRED: contextvars.ContextVar[bool] = contextvars.ContextVar("alphanav_domains_deferred", default=False)


@dataclass(frozen=True, slots=True)
class Domain:
    """The values a numeric setting may take: finite, within ``[lo, hi]`` (each bound open or closed, or none)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    integer: bool = False
    #: What a special value means, for the documentation (``"0: off"``).
    note: str = ""

    def contains(self, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if self.integer and not isinstance(value, int):
            return False
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            return False
        return not (self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi))

    def describe(self) -> str:
        """``a finite number > 0 s``, ``an integer within 0..99``, ``a finite number within [-90, 90] deg``."""
        kind = "an integer" if self.integer else "a finite number"
        unit = f" {self.unit}" if self.unit else ""
        lo, hi = _num(self.lo), _num(self.hi)
        if self.lo is not None and self.hi is not None:
            if self.integer and not self.lo_open and not self.hi_open:
                text = f"{kind} within {lo}..{hi}{unit}"
            else:
                text = f"{kind} within {'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}{unit}"
        elif self.lo is not None:
            text = f"{kind} {'>' if self.lo_open else '>='} {lo}{unit}"
        elif self.hi is not None:
            text = f"{kind} {'<' if self.hi_open else '<='} {hi}{unit}"
        else:
            text = f"{kind}{unit and ' in' + unit}"
        return f"{text} ({self.note})" if self.note else text


def _num(x: float | None) -> str:
    if x is None:
        return ""
    if isinstance(x, int):
        return str(x)
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def above(lo: float, unit: str = "", *, note: str = "") -> Domain:
    """Finite and ``> lo``."""
    return Domain(lo=lo, lo_open=True, unit=unit, note=note)


def at_least(lo: float, unit: str = "", *, note: str = "") -> Domain:
    """Finite and ``>= lo``."""
    return Domain(lo=lo, unit=unit, note=note)


def within(lo: float, hi: float, unit: str = "", *, lo_open: bool = False, note: str = "") -> Domain:
    """Finite and within ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    return Domain(lo=lo, hi=hi, lo_open=lo_open, unit=unit, note=note)


def count(lo: int = 1, hi: int | None = None, *, note: str = "") -> Domain:
    """An integer ``>= lo`` (and ``<= hi``)."""
    return Domain(lo=lo, hi=hi, integer=True, note=note)


def any_finite(unit: str = "", *, note: str = "") -> Domain:
    """Any finite number."""
    return Domain(unit=unit, note=note)


def setting(default: Any, domain: Domain) -> Any:
    """A dataclass field with its default and its domain (read by :func:`check_domains`)."""
    return dataclasses.field(default=default, metadata={"domain": domain})


def domain_of(f: dataclasses.Field[Any]) -> Domain | None:
    """The domain a field declares, if any."""
    d = f.metadata.get("domain")
    return d if isinstance(d, Domain) else None


def _components(value: Any) -> Iterator[Any]:
    if isinstance(value, tuple):
        for v in value:
            yield from _components(v)
    else:
        yield value


def _outside(obj: Any) -> Iterator[tuple[str, str]]:
    for f in dataclasses.fields(obj):
        domain = domain_of(f)
        if domain is None:
            continue
        value = getattr(obj, f.name)
        if value is None:  # an optional setting left unset
            continue
        if not all(domain.contains(v) for v in _components(value)):  # a vector or matrix: every component
            yield f.name, f"expected {domain.describe()}, got {value!r}"


def check_domains(obj: Any) -> None:
    """Raise ``ValueError`` naming every field of ``obj`` outside its domain (unless :func:`deferred`)."""
    if _DEFERRED.get():
        return
    problems = list(_outside(obj))
    if problems:
        raise ValueError("; ".join(f"{name}: {what}" for name, what in problems))


def domain_errors(obj: Any) -> list[tuple[str, str]]:
    """``(field name, what was expected and got)`` for every field of ``obj`` outside its domain (not the fields
    of the dataclasses it holds: the loader checks each table as it builds it)."""
    return list(_outside(obj))


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Within this block :func:`check_domains` checks nothing: the caller asks :func:`domain_errors` instead
    (to report every error with its key path, not the first one raised)."""
    token = _DEFERRED.set(True)
    try:
        yield
    finally:
        _DEFERRED.reset(token)
