"""Map TOML tables onto frozen configuration dataclasses, with one clear message per mistake.

Every configuration object of alphanav is a dataclass of plain types (str, int, float, bool, enums, tuples,
nested dataclasses, tuples of dataclasses, optional values). :func:`build` turns a parsed TOML table into one
with msgspec's typed conversion, and reports every unknown key, wrong type, missing value and value outside its
domain as a :class:`ConfigError` that names the key path, the file and the line where the key (or its table)
appears, and what was expected.
"""

from __future__ import annotations

import dataclasses
import enum
import re
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

import msgspec

from alphanav.estimator.domain import deferred, domain_errors

from .errors import ConfigError

T = TypeVar("T")


class SourceText:
    """The text of a TOML file, for finding the line of a key path (tomllib does not keep positions).

    Key paths are dotted with array indices, as :func:`build` makes them: ``mavlink[1].link.url``,
    ``can[0].signals.angular_rate.x``. Arrays of tables (``[[mavlink]]``) are counted in order, so the second
    ``[[mavlink]]`` header is ``mavlink[1]``; a key is looked for in its table as ``key =``, as a dotted key
    (``link.url =``) or inside an inline table or array (``link = { url = ... }``).
    """

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")

    def __init__(self, path: Path | str | None, text: str) -> None:
        self.path = str(path) if path is not None else "<config>"
        self.lines = text.splitlines()
        #: (indexed path of the table, line index of its header); the root table first.
        self._tables: list[tuple[str, int]] = [("", -1)]
        arrays: dict[str, int] = {}  # indexed path of an array of tables -> index of its latest element
        for i, line in enumerate(self.lines):
            m = self._HEADER.match(line)
            if m is None:
                continue
            names = [n.strip().strip("\"'") for n in m.group(2).split(".")]
            path = ""
            for depth, name in enumerate(names):
                path = f"{path}.{name}" if path else name
                if depth == len(names) - 1 and m.group(1) == "[[":
                    index = arrays.get(path, -1) + 1
                    for nested in [k for k in arrays if k.startswith(path + "[")]:
                        del arrays[nested]  # a new element: its own nested arrays start again
                    arrays[path] = index
                    path = f"{path}[{index}]"
                elif path in arrays:
                    path = f"{path}[{arrays[path]}]"
            self._tables.append((path, i))

    def where(self, key_path: str) -> str:
        """``file:line`` of ``key_path`` (or of the deepest table of it that can be found), else the file name."""
        line = self._find(key_path)
        return f"{self.path}:{line}" if line else self.path

    def _find(self, key_path: str) -> int | None:
        best, header = "", -1
        for table, at in self._tables:
            inside = not table or key_path == table or key_path.startswith(table + ".")
            if inside and len(table) >= len(best):
                best, header = table, at
        rest = key_path[len(best) :].lstrip(".")
        names = [n for n in re.split(r"\.|\[\d+\]", rest) if n]
        end = next((at for _, at in self._tables if at > header), len(self.lines))
        body = range(header + 1, end)
        found: int | None = None
        for depth in range(len(names), 0, -1):  # the longest dotted key written at the start of a line
            key = re.compile(r"^\s*" + r"\s*\.\s*".join(map(re.escape, names[:depth])) + r"\s*=")
            found = next((i for i in body if key.match(self.lines[i])), None)
            if found is not None:
                if depth < len(names):  # the rest is inside an inline table or array that starts there
                    last = re.compile(r"(^|[{,\s])" + re.escape(names[-1]) + r"\s*=")
                    found = next((i for i in range(found, end) if last.search(self.lines[i])), found)
                break
        if found is not None:
            return found + 1
        return header + 1 if header >= 0 else None


def _type_name(tp: Any) -> str:
    if isinstance(tp, type):
        if issubclass(tp, enum.Enum):
            return "one of " + ", ".join(repr(m.value) for m in tp)
        if dataclasses.is_dataclass(tp):
            return "a table"
        return {"str": "a string", "int": "an integer", "float": "a number", "bool": "true or false"}.get(
            tp.__name__, tp.__name__
        )
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp) if a is not type(None))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"an array of {_type_name(args[0])}"
        return f"an array of {len(args)} values"
    return str(tp)


def _segments(path: str) -> list[str | int]:
    """``can[0].bus.channel`` -> ``["can", 0, "bus", "channel"]``."""
    out: list[str | int] = []
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        out.append(int(index) if index else name)
    return out


def _join(prefix: str, rest: str) -> str:
    if not rest:
        return prefix
    if not prefix:
        return rest.lstrip(".")
    return prefix + (rest if rest.startswith("[") else "." + rest.lstrip("."))


def _members(tp: Any) -> list[Any]:
    """The non-None members of an optional or union type (or the type itself)."""
    if get_origin(tp) in (Union, types.UnionType):
        return [a for a in get_args(tp) if a is not type(None)]
    return [tp]


def _type_at(tp: Any, segments: list[str | int]) -> Any:
    """The declared type at a key path under ``tp`` (``typing.Any`` where it cannot be followed)."""
    for seg in segments:
        members = _members(tp)
        if isinstance(seg, int):
            tuples = [m for m in members if get_origin(m) is tuple]
            if not tuples:
                return typing.Any
            args = get_args(tuples[0])
            tp = args[0] if len(args) == 2 and args[1] is Ellipsis else (args[seg] if seg < len(args) else typing.Any)
        else:
            tables = [m for m in members if isinstance(m, type) and dataclasses.is_dataclass(m)]
            if not tables:
                return typing.Any
            tp = get_type_hints(tables[0]).get(seg, typing.Any)
    return tp


def _value_at(value: Any, segments: list[str | int]) -> Any:
    for seg in segments:
        found = (isinstance(seg, int) and isinstance(value, list) and seg < len(value)) or (
            isinstance(seg, str) and isinstance(value, dict) and seg in value
        )
        if not found:
            return None
        value = value[seg]
    return value


def _from_msgspec(exc: msgspec.ValidationError, tp: Any, value: Any, key: str, src: SourceText) -> ConfigError:
    """msgspec's ``message - at `$.path``` as this module's message, with the key path, file and line."""
    text = str(exc)
    message, _, at = text.rpartition(" - at `")
    if not _:
        message, at = text, "$`"
    rel = at.rstrip("`")[1:]  # "$.a.b[0]" -> ".a.b[0]"
    path = _join(key, rel)
    segments = _segments(rel)
    missing = re.fullmatch(r"Object missing required field `(\w+)`", message)
    if missing:
        name = missing[1]
        field_type = _type_at(tp, [*segments, name])
        return ConfigError(
            f"missing value: {_type_name(field_type)} is required",
            key=_join(path, name),
            where=src.where(path) if path else src.path,
        )
    if message.startswith(("Expected `", "Invalid enum value")):
        found = _value_at(value, segments)
        shown = "a table" if isinstance(found, dict) else repr(found)
        return ConfigError(
            f"expected {_type_name(_type_at(tp, segments))}, got {shown}", key=path, where=src.where(path)
        )
    # a dataclass's own check of combinations of its values (__post_init__): point at a key the message names
    table = _value_at(value, segments)
    named = (
        [n for n in table if re.search(rf"(?<![\w.]){re.escape(n)}(?!\w)", message)] if isinstance(table, dict) else []
    )
    target = _join(path, named[0]) if named else path
    return ConfigError(message, key=target, where=src.where(target) if target else src.path)


def _tables(tp: Any) -> list[type]:
    return [m for m in _members(tp) if isinstance(m, type) and dataclasses.is_dataclass(m)]


def _convert(value: Any, tp: Any, key: str, src: SourceText) -> Any:
    """One value of a table: a table recursively (:func:`build`), an array of tables element by element, the
    rest by msgspec."""
    tables = _tables(tp)
    if isinstance(value, dict) and tables:
        return build(tables[0], value, src, prefix=key)
    tuples = [m for m in _members(tp) if get_origin(m) is tuple]
    if isinstance(value, list) and tuples and any(_tables(a) for a in get_args(tuples[0])):
        errors: list[ConfigError] = []
        items = []
        for i, item in enumerate(value):
            try:
                items.append(_convert(item, _type_at(tp, [i]), f"{key}[{i}]", src))
            except ConfigError as exc:
                errors += exc.errors
        if errors:
            raise ConfigError.of(errors)
        value = items
    try:
        with deferred():
            return msgspec.convert(value, tp, strict=True, from_attributes=True)
    except msgspec.ValidationError as exc:
        raise _from_msgspec(exc, tp, value, key, src) from None


def build(cls: type[T], table: dict[str, Any], src: SourceText, *, prefix: str = "") -> T:
    """Build the dataclass ``cls`` from a TOML ``table``; missing keys take the dataclass defaults.

    The values are converted by msgspec (``strict``: no string for a number, no number for a boolean); this
    module adds what msgspec does not do: unknown keys, the ``FILE:LINE`` of each key path, and every mistake of
    the file reported, not only the first: each table is built on its own, and the fields outside their domain
    (:mod:`estimator.domain`) are all named.

    Raises
    ------
    ConfigError
        For every unknown key, value of the wrong type, missing required value, value outside its domain, or
        value the dataclass's own ``__post_init__`` refuses (its ``ValueError`` message is kept): one error
        holding them all (:attr:`ConfigError.errors`), in file order.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    errors: list[ConfigError] = []
    kwargs: dict[str, Any] = {}
    for name, value in table.items():
        path = f"{prefix}.{name}" if prefix else name
        if name not in fields:
            known = ", ".join(sorted(fields))
            errors.append(ConfigError(f"unknown key (known here: {known})", key=path, where=src.where(path)))
            continue
        try:
            kwargs[name] = _convert(value, hints[name], path, src)
        except ConfigError as exc:
            errors += exc.errors
    if errors:
        raise ConfigError.of(errors)
    try:
        with deferred():
            obj: T = msgspec.convert(kwargs, cls, from_attributes=True)
    except msgspec.ValidationError as exc:
        raise _from_msgspec(exc, cls, table, prefix, src) from None
    for name, what in domain_errors(obj):
        path = f"{prefix}.{name}" if prefix else name
        errors.append(ConfigError(what, key=path, where=src.where(path)))
    if errors:
        raise ConfigError.of(errors)
    return obj
