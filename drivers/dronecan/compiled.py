"""Precompiled DSDL payload decoders, built once from the ``dronecan`` library's parsed types, checked against it.

The library decodes a payload by turning it into a string of '0' and '1' characters and slicing it field by
field (``dronecan.transport.CompoundValue._unpack``): exact, but about a quarter of a millisecond per message here,
a third of a core for a saturated bus on this machine and more than a whole embedded ARM core. :func:`compile_type`
walks the same parsed type (``dronecan.dsdl.CompoundType``: its fields, primitive bit lengths, array modes, nested
types) once and returns a decoder that reads the payload as one integer with shifts and masks, following the
library's rules exactly:

- the payload is a big-endian bit stream; a field of more than 8 bits is stored little-endian by bytes (the
  library's ``be_from_le_bits``: the field's bits cut into bytes from the left, the byte order reversed);
- float16 through a table of the library's own ``f32_from_f16`` (libuavcan's conversion), float32/64 by IEEE;
- a dynamic array is prefixed by its length in ``max_size.bit_length()`` bits, unless it is the last field of the
  message and its items take at least 8 bits (tail array optimization): then it takes every remaining whole byte;
- a length beyond ``max_size`` raises IndexError, a field cut short by the end of the payload ValueError (the
  library's exceptions); void padding beyond the end is no error, nor are bits left over.

Unions are not compiled (:func:`compile_type` raises NotImplementedError: the caller keeps the library's decoder).
The test ``tests/drivers/dronecan/test_dronecan_compiled.py`` decodes random and mangled payloads both ways.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

#: (value, bit offset after it) from (payload as an int, payload bit length, bit offset, tail array optimization)
Reader = Callable[[int, int, int, bool], tuple[Any, int]]

_F16: tuple[float, ...] | None = None


def _f16_table() -> tuple[float, ...]:
    global _F16  # noqa: PLW0603 (built once, on first use)
    if _F16 is None:
        from dronecan.transport import f32_from_f16  # noqa: PLC0415 (the library's own conversion)

        _F16 = tuple(f32_from_f16(i) for i in range(1 << 16))
    return _F16


def _swap(n: int) -> Callable[[int], int]:
    """The library's byte reversal of an ``n``-bit field read from the stream."""
    if n <= 8:
        return lambda raw: raw
    if n % 8 == 0:
        nbytes = n // 8
        return lambda raw: int.from_bytes(raw.to_bytes(nbytes, "big"), "little")
    widths = [min(8, n - 8 * i) for i in range((n + 7) // 8)]

    def swap(raw: int) -> int:
        out = 0
        rest = n
        for i, w in enumerate(widths):
            rest -= w
            out |= ((raw >> rest) & ((1 << w) - 1)) << (8 * i)
        return out

    return swap


def _primitive(t: Any) -> Reader:
    from dronecan.dsdl import PrimitiveType  # noqa: PLC0415

    n = int(t.bitlen)
    mask = (1 << n) - 1
    swap = _swap(n)
    kind = t.kind
    if kind == PrimitiveType.KIND_BOOLEAN:
        convert: Callable[[int], Any] = bool
    elif kind == PrimitiveType.KIND_UNSIGNED_INT:
        convert = int
    elif kind == PrimitiveType.KIND_SIGNED_INT:
        half, full = 1 << (n - 1), 1 << n

        def convert(u: int) -> Any:
            return u - full if u >= half else u
    elif n == 16:
        table = _f16_table()
        convert = table.__getitem__
    elif n == 32:
        unpack32 = struct.Struct("<f").unpack
        convert = lambda u: unpack32(u.to_bytes(4, "little"))[0]  # noqa: E731
    elif n == 64:
        unpack64 = struct.Struct("<d").unpack
        convert = lambda u: unpack64(u.to_bytes(8, "little"))[0]  # noqa: E731
    else:
        raise NotImplementedError(f"float{n}")

    def read(v: int, total: int, o: int, tao: bool) -> tuple[Any, int]:
        end = o + n
        if end > total:
            raise ValueError(f"Not enough bits; need {n} but got {max(0, total - o)}")
        return convert(swap((v >> (total - end)) & mask)), end

    return read


def _void(t: Any) -> Reader:
    n = int(t.bitlen)

    def read(v: int, total: int, o: int, tao: bool) -> tuple[Any, int]:
        return None, o + n

    return read


def _array(t: Any) -> Reader:
    from dronecan.dsdl import ArrayType  # noqa: PLC0415

    item = _reader(t.value_type)
    max_size = int(t.max_size)
    if t.mode == ArrayType.MODE_STATIC:

        def read_static(v: int, total: int, o: int, tao: bool) -> tuple[Any, int]:
            out = []
            last = max_size - 1
            for i in range(max_size):
                value, o = item(v, total, o, tao and i == last)
                out.append(value)
            return out, o

        return read_static
    tao_ok = t.value_type.get_min_bitlen() >= 8
    width = max_size.bit_length()
    count_reader = _primitive(SimpleNamespace(bitlen=width, kind=1))  # an unsigned length field

    def read_dynamic(v: int, total: int, o: int, tao: bool) -> tuple[Any, int]:
        out = []
        if tao and tao_ok:
            while total - o >= 8:
                value, o = item(v, total, o, False)
                out.append(value)
            return out, total
        count, o = count_reader(v, total, o, False)
        for i in range(count):
            if i >= max_size:
                raise IndexError(f"Array already full (max size {max_size})")
            value, o = item(v, total, o, tao and i == count - 1)
            out.append(value)
        return out, o

    return read_dynamic


def _compound(t: Any) -> Reader:
    if getattr(t, "union", False):
        raise NotImplementedError(f"{t.full_name} is a union")
    fields = [(f.name, _reader(f.type)) for f in t.fields]
    last = len(fields) - 1

    def read(v: int, total: int, o: int, tao: bool) -> tuple[Any, int]:
        values = {}
        for i, (name, reader) in enumerate(fields):
            value, o = reader(v, total, o, tao and i == last)
            if name:  # void padding has no name
                values[name] = value
        return SimpleNamespace(**values), o

    return read


def _reader(t: Any) -> Reader:
    from dronecan.dsdl import ArrayType, CompoundType, PrimitiveType, VoidType  # noqa: PLC0415

    if isinstance(t, PrimitiveType):
        return _primitive(t)
    if isinstance(t, VoidType):
        return _void(t)
    if isinstance(t, ArrayType):
        return _array(t)
    if isinstance(t, CompoundType):
        return _compound(t)
    raise NotImplementedError(f"DSDL type {t!r}")


def compile_type(dtype: Any, *, tao: bool = True) -> Callable[[bytes], Any]:
    """A decoder of ``dtype``'s payloads (a message type): ``payload -> value`` with the library's field names.

    ``tao=False``: without tail array optimization (a transfer in CAN FD frames: the last dynamic array has its
    length field too, and zero padding may follow it).

    Raises
    ------
    NotImplementedError
        ``dtype`` holds a union (or a type this compiler does not know).
    """
    read = _compound(dtype)

    def decode(payload: bytes) -> Any:
        total = 8 * len(payload)
        value, _ = read(int.from_bytes(payload, "big"), total, 0, tao)
        return value

    return decode
