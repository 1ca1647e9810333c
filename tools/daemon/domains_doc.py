"""``docs/configuration-domains.md``: the domain of every numeric setting, written from the dataclasses.

::

    python -m alphanav.tools.daemon.domains_doc --write   # regenerate the file
    python -m alphanav.tools.daemon.domains_doc           # print it

The table is made from the domains the fields declare (:mod:`estimator.domain`), so it cannot disagree with
what ``alphanav check-config`` enforces; ``tests/tools/test_config_domains.py`` checks that the file is current.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import types
from pathlib import Path
from typing import Any, Union, get_args, get_origin, get_type_hints

from alphanav.estimator.domain import domain_of

from .config import DaemonConfig

DOC = Path(__file__).resolve().parents[2] / "docs" / "configuration-domains.md"

HEADER = """\
# Configuration domains

Every numeric setting has a domain: finite (NaN and infinities are never a setting), its sign or range, its
unit. `alphanav check-config`, `alphanav run` and `alphanav replay --config` check every value against it when
the file is loaded and report every value outside it, with every other mistake of the file, one a line:

    alphanav.toml:24: estimator.init.lat_deg: expected a finite number within [-90, 90] deg, got 1000.0
    alphanav.toml:25: estimator.init.heading_deg: expected a finite number within [-360, 360] deg, got nan

The domains are declared once, on the dataclass fields (`setting(default, domain)`, `estimator/domain.py`), and
checked by one helper that every configuration dataclass shares; the same check runs when a configuration is
built in code. A vector or matrix setting (`lever_arm_b`, `C_bs`) applies its domain to each component. An
optional setting (default "unset") may be left out. `<triad>` is any of `angular_acceleration`,
`specific_force`, `angular_rate`; `<axis>` any of `x`, `y`, `z`; `<signal>` any signal of the GPS map.
Settings that are not numbers (names, enumerations, paths) are checked by their own parts and are not listed
here; `[[can]]` and `[[mavlink]]` tables repeat, written `can[]` and `mavlink[]` below.

This file is written by `python -m alphanav.tools.daemon.domains_doc --write` from the code.

| key | default | domain |
| --- | --- | --- |
"""


def _tables(tp: Any) -> list[type]:
    members = get_args(tp) if get_origin(tp) in (Union, types.UnionType) else (tp,)
    out: list[type] = []
    for m in members:
        if isinstance(m, type) and dataclasses.is_dataclass(m):
            out.append(m)
        elif get_origin(m) is tuple:  # a repeated table, of one kind or several (CAN: DBC or DroneCAN)
            out += [t for a in get_args(m) if a is not Ellipsis for t in _tables(a)]
    return out


def _default(f: dataclasses.Field[Any]) -> str:
    if f.default is dataclasses.MISSING:
        return "(required)"
    if f.default is None:
        return "unset"
    return repr(f.default).replace("|", "\\|")


def rows(cls: type = DaemonConfig, prefix: str = "") -> list[tuple[str, str, str]]:
    """``(key path, default, domain)`` of every numeric setting under ``cls``, in declaration order."""
    out: list[tuple[str, str, str]] = []
    hints = get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        repeated = get_origin(tp) is tuple or any(get_origin(a) is tuple for a in get_args(tp))
        path = f"{prefix}.{f.name}" if prefix else f.name
        domain = domain_of(f)
        if domain is not None:
            out.append((path, _default(f), domain.describe()))
        for table in _tables(tp):
            out += rows(table, f"{path}[]" if repeated else path)
    if prefix:
        return out
    named = [(_generic(k), d, dom) for k, d, dom in out]
    unique: dict[str, tuple[str, str, str]] = {}
    for row in named:  # the IMU kinds, axes, GPS signals: once
        unique.setdefault(row[0], row)
    return list(unique.values())


_GENERIC = [
    (re.compile(r"signals\.(angular_acceleration|specific_force|angular_rate)\."), "signals.<triad>."),
    (re.compile(r"signals\.<triad>\.[xyz]\."), "signals.<triad>.<axis>."),
    (re.compile(r"signals\.gps\.(?!lever|min_fix|max_time|epoch|counter|time_)\w+\."), "signals.gps.<signal>."),
]


def _generic(key: str) -> str:
    """A key of one of several tables of one shape, named once (``signals.<triad>.<axis>.scale``)."""
    for pattern, name in _GENERIC:
        key = pattern.sub(name, key)
    return key


def text() -> str:
    """The whole document."""
    return HEADER + "".join(f"| `{k}` | `{d}` | {dom} |\n" for k, d, dom in rows())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--write", action="store_true", help=f"write {DOC}")
    args = parser.parse_args(argv)
    if args.write:
        DOC.parent.mkdir(exist_ok=True)
        DOC.write_text(text())
    else:
        print(text(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
