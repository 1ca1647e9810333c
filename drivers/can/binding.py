"""The signal map bound to a DBC: every name resolved, every unit converted, once, at start-up.

:func:`bind` checks a :class:`~drivers.can.config.SignalMap` against a cantools database and raises one
ValueError listing every problem (unknown message or signal, wrong unit, a counter that is not an integer, ...),
each naming the map field it came from, so a user's DBC and map are fixed in one round. The result is what the
hot path needs: per message a compiled :class:`~drivers.can.codec.MessageCodec`, per epoch group the positions of
its counter, time stamp, status and values in those messages' extracted tuples, with their SI factors.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields

import cantools.database.can as cdb

from alphanav.drivers.can.codec import MessageCodec, SignalLayout, compile_message, layout_of
from alphanav.drivers.can.config import ArrayMap, GpsMap, SignalMap, SignalRef, TriadMap
from alphanav.drivers.can.units import si_factor

#: Dimension of each mapped quantity, for the unit check.
TRIAD_DIMENSIONS = {
    "angular_acceleration": "angular_acceleration",
    "specific_force": "acceleration",
    "angular_rate": "angular_rate",
}
GPS_DIMENSIONS = {
    "lat": "angle",
    "lon": "angle",
    "height": "length",
    "pos_std_ne": "length",
    "pos_std_d": "length",
    "vel_n": "speed",
    "vel_e": "speed",
    "vel_d": "speed",
    "vel_std": "speed",
}
GPS_RAW_FIELDS = ("vel_valid", "fix_type", "num_sats")  # read as raw integers


def channel_field(k: int) -> str:
    """The name of channel ``k``'s value in :attr:`GroupBinding.values` (and in problem messages)."""
    return f"channels[{k}]"


@dataclass(frozen=True)
class ValueSlot:
    """Where a value sits (message slot in the group, index in that message's tuple) and its conversion to SI.

    SI value = ``(raw * dbc_scale + dbc_offset) * factor``; the parenthesis is cantools' own physical value.
    """

    slot: int
    index: int
    dbc_scale: float
    dbc_offset: float
    factor: float  # unit factor * scale * sign


@dataclass(frozen=True)
class GroupBinding:
    """One epoch group (a triad or the GPS fix): its messages and where its fields sit in them."""

    kind: str  # "angular_acceleration", "specific_force", "angular_rate", "gps" or "accel_array"
    messages: tuple[str, ...]  # the group's messages, by slot
    counter: tuple[int, ...] | None  # per slot, index of the counter in the extracted tuple; None: no counter
    counter_modulus: int
    time: tuple[int, int] | None  # (slot, index) of the raw sensor time stamp
    time_tick_s: float
    time_modulus: int
    status: tuple[int, int] | None  # (slot, index) of the status signal
    status_reject_mask: int
    values: dict[str, ValueSlot]  # field name (x, y, z or a GpsMap field) -> where and how
    # raw integer fields (GPS fix_type, num_sats, vel_valid; an array's layout version) -> (slot, index)
    raw: dict[str, tuple[int, int]]
    config: TriadMap | GpsMap | ArrayMap

    def indices(self, slot: int) -> tuple[int, ...]:
        """The positions in message ``slot``'s extracted tuple that this group reads, sorted."""
        used = {v.index for v in self.values.values() if v.slot == slot}
        used.update(i for s, i in self.raw.values() if s == slot)
        for at in (self.time, self.status):
            if at is not None and at[0] == slot:
                used.add(at[1])
        if self.counter is not None:
            used.add(self.counter[slot])
        return tuple(sorted(used))


@dataclass(frozen=True)
class Binding:
    """The bound map: codecs by message name, and the groups."""

    codecs: dict[str, MessageCodec]
    groups: tuple[GroupBinding, ...]
    database: cdb.Database


class _Problems:
    def __init__(self, db: cdb.Database) -> None:
        self.items: list[str] = []
        self.db = db

    def message(self, name: str, where: str) -> cdb.Message | None:
        try:
            return self.db.get_message_by_name(name)
        except KeyError:
            names = [m.name for m in self.db.messages]
            near = difflib.get_close_matches(name, names, n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else f"; the DBC has {sorted(names)}"
            self.items.append(f"{where}: unknown message {name!r}{hint}")
            return None

    def signal(self, message: cdb.Message, name: str, where: str) -> cdb.Signal | None:
        for s in message.signals:
            if s.name == name:
                return s
        names = [s.name for s in message.signals]
        near = difflib.get_close_matches(name, names, n=3)
        hint = f" (did you mean {', '.join(near)}?)" if near else f"; it has {sorted(names)}"
        self.items.append(f"{where}: message {message.name} has no signal {name!r}{hint}")
        return None


def _refs(group: TriadMap | GpsMap | ArrayMap) -> Iterator[tuple[str, SignalRef]]:
    if isinstance(group, ArrayMap):
        for k, ref in enumerate(group.channels):
            yield channel_field(k), ref
        return
    for f in fields(group):
        value = getattr(group, f.name)
        if isinstance(value, SignalRef):
            yield f.name, value


def bind(signal_map: SignalMap, db: cdb.Database) -> Binding:
    """Check ``signal_map`` against ``db`` and compile what the decoder needs.

    Raises
    ------
    ValueError
        Listing every problem found, each with the map field it came from.
    """
    problems = _Problems(db)
    wanted: dict[str, list[str]] = {}  # message -> signals to extract, in order of first use
    groups_cfg = [
        (name, getattr(signal_map, name))
        for name in ("angular_acceleration", "specific_force", "angular_rate", "gps", "accel_array")
        if getattr(signal_map, name) is not None
    ]
    if not groups_cfg:
        problems.items.append("signals: the map names no quantity (angular_acceleration, ..., gps)")

    def want(msg: str, sig: str) -> None:
        lst = wanted.setdefault(msg, [])
        if sig not in lst:
            lst.append(sig)

    plans = []
    for kind, cfg in groups_cfg:
        plan = _plan_group(kind, cfg, problems, want)
        if plan is not None:
            plans.append(plan)
    codecs: dict[str, MessageCodec] = {}
    for msg_name, sigs in wanted.items():
        try:
            codecs[msg_name] = compile_message(db.get_message_by_name(msg_name), sigs)
        except ValueError as exc:
            problems.items.append(f"signals: {exc}")
    if problems.items:
        raise ValueError("signal map does not fit the DBC:\n  " + "\n  ".join(problems.items))
    return Binding(codecs=codecs, groups=tuple(p(codecs) for p in plans), database=db)


def _plan_group(
    kind: str, cfg: TriadMap | GpsMap | ArrayMap, problems: _Problems, want: Callable[[str, str], None]
) -> Callable[[dict[str, MessageCodec]], GroupBinding] | None:
    """Check one group; return a function that builds its GroupBinding once the codecs exist (None on errors)."""
    n_before = len(problems.items)
    where = f"signals.{kind}"
    messages: list[str] = []

    def use(ref_where: str, msg_name: str, sig_name: str) -> tuple[cdb.Message, cdb.Signal] | None:
        message = problems.message(msg_name, ref_where)
        if message is None:
            return None
        signal = problems.signal(message, sig_name, ref_where)
        if signal is None:
            return None
        if msg_name not in messages:
            messages.append(msg_name)
        want(msg_name, sig_name)
        return message, signal

    value_specs: dict[str, tuple[str, str, float]] = {}  # field -> (message, signal, factor)
    raw_specs: dict[str, tuple[str, str]] = {}
    for field_name, ref in _refs(cfg):
        got = use(f"{where}.{field_name}", ref.message, ref.signal)
        if got is None:
            continue
        message, signal = got
        if isinstance(cfg, GpsMap) and field_name in GPS_RAW_FIELDS:
            if _integer(message, signal, f"{where}.{field_name}", problems):
                raw_specs[field_name] = (ref.message, ref.signal)
            continue
        if isinstance(cfg, TriadMap):
            dimension = TRIAD_DIMENSIONS[kind]
        elif isinstance(cfg, ArrayMap):
            dimension = "acceleration"
        else:
            dimension = GPS_DIMENSIONS[field_name]
        try:
            unit_factor = si_factor(ref.unit or signal.unit or "", dimension, where=f"{where}.{field_name}")
        except ValueError as exc:
            problems.items.append(str(exc))
            continue
        value_specs[field_name] = (ref.message, ref.signal, unit_factor * ref.scale * ref.sign)

    time_spec = None
    if cfg.time_message:
        got = use(f"{where}.time_signal", cfg.time_message, cfg.time_signal)
        if got is not None and _integer(*got, f"{where}.time_signal", problems, unsigned=True, scaled=True):
            layout = layout_of(*got)
            tick = cfg.time_tick_s
            if not tick:
                try:
                    tick = float(got[1].scale) * si_factor(got[1].unit or "", "time", where=f"{where}.time_signal")
                except ValueError as exc:
                    problems.items.append(f"{exc} (or set time_tick_s)")
            if got[1].offset:
                problems.items.append(f"{where}.time_signal: {cfg.time_signal} has an offset; a clock has none")
            time_spec = (cfg.time_message, cfg.time_signal, tick, cfg.time_modulus or 1 << layout.length)

    status_spec = None
    if isinstance(cfg, TriadMap | ArrayMap) and cfg.status_message:
        got = use(f"{where}.status_signal", cfg.status_message, cfg.status_signal)
        if got is not None and _integer(got[0], got[1], f"{where}.status_signal", problems):
            status_spec = (cfg.status_message, cfg.status_signal)
    if isinstance(cfg, ArrayMap) and cfg.version_message:  # read raw: its declared range is the check
        got = use(f"{where}.version_signal", cfg.version_message, cfg.version_signal)
        if got is not None and _integer(got[0], got[1], f"{where}.version_signal", problems):
            raw_specs["version"] = (cfg.version_message, cfg.version_signal)

    counter_modulus = 0
    if cfg.counter_signal:
        for msg_name in list(messages):
            got = use(f"{where}.counter_signal", msg_name, cfg.counter_signal)
            if got is not None and _integer(got[0], got[1], f"{where}.counter_signal", problems, unsigned=True):
                modulus = cfg.counter_modulus or 1 << got[1].length
                if counter_modulus and modulus != counter_modulus:
                    problems.items.append(f"{where}.counter_signal: counters of different widths in {messages}")
                counter_modulus = modulus
    elif len(messages) > 1:
        problems.items.append(f"{where}: {len(messages)} messages {messages} need a counter_signal to pair them")
    if len(problems.items) > n_before:
        return None
    slot_of = {name: i for i, name in enumerate(messages)}

    def build(codecs: dict[str, MessageCodec]) -> GroupBinding:
        def at(msg: str, sig: str) -> tuple[int, int]:
            return slot_of[msg], codecs[msg].index(sig)

        values = {}
        for field_name, (msg, sig, factor) in value_specs.items():
            layout: SignalLayout = codecs[msg].layouts[codecs[msg].index(sig)]
            slot, index = at(msg, sig)
            values[field_name] = ValueSlot(
                slot=slot,
                index=index,
                dbc_scale=layout.scale,
                dbc_offset=layout.offset,
                factor=factor,
            )
        return GroupBinding(
            kind=kind,
            messages=tuple(messages),
            counter=tuple(codecs[m].index(cfg.counter_signal) for m in messages) if cfg.counter_signal else None,
            counter_modulus=counter_modulus,
            time=at(time_spec[0], time_spec[1]) if time_spec else None,
            time_tick_s=time_spec[2] if time_spec else 0.0,
            time_modulus=time_spec[3] if time_spec else 0,
            status=at(*status_spec) if status_spec else None,
            status_reject_mask=cfg.status_reject_mask if isinstance(cfg, TriadMap | ArrayMap) else 0,
            values=values,
            raw={name: at(msg, sig) for name, (msg, sig) in raw_specs.items()},
            config=cfg,
        )

    return build


def _integer(
    message: cdb.Message,
    signal: cdb.Signal,
    where: str,
    problems: _Problems,
    *,
    unsigned: bool = False,
    scaled: bool = False,
) -> bool:
    """A counter, clock, status or enumeration is read raw: an integer signal, scale 1 and offset 0 unless
    ``scaled`` (a clock's scale is its tick)."""
    what = f"{where}: {message.name}.{signal.name}"
    if signal.conversion.is_float:
        problems.items.append(f"{what} is a float signal, an integer is needed")
        return False
    if unsigned and signal.is_signed:
        problems.items.append(f"{what} is signed, an unsigned integer is needed")
        return False
    if not scaled and (signal.scale != 1 or signal.offset != 0):
        problems.items.append(f"{what} has scale {signal.scale} and offset {signal.offset}; it is read raw (1, 0)")
        return False
    return True
