"""The project dialect, pinned: the pymavlink module generated from ``drivers/mavlink/alphanav.xml``.

pymavlink chooses its dialect through process-wide state. Importing ``pymavlink.mavutil`` sets the environment
variable ``MAVLINK_DIALECT`` to ``"all"`` when it is missing and loads that dialect (MAVLink 1 unless ``MAVLINK20``
is set); ``mavutil.mavlink_connection`` then builds every connection's parser from the module global
``mavutil.mavlink``, which ``set_dialect`` and a connection's ``auto_mavlink_version`` (on the first MAVLink 2
byte it sees, it sets ``MAVLINK20=1`` and reloads the dialect) change for the whole process. There is no argument
to pass a module of one's own.

This driver never depends on that global: it imports the generated module directly, frames and decodes the bytes
itself with the module's message classes (:mod:`drivers.mavlink.framing`), and gives each connection it opens a
parser object of this module (:func:`new_mavlink`) that is only used to send. Connections' ``recv_msg`` (the path
that switches the global) is never called.
"""

from __future__ import annotations

import re
import struct
from typing import Any

from alphanav.drivers.mavlink.generated import alphanav as mavlink

# The generated module reads MAV_IGNORE_CRC from the environment at import time: set, pymavlink's own decode
# would accept corrupted messages. The framer checks CRCs itself; this keeps the module's senders and decoders,
# used by tests and tools, independent of the environment too.
mavlink.MAVLINK_IGNORE_CRC = 0

WIRE_PROTOCOL_VERSION: str = mavlink.WIRE_PROTOCOL_VERSION


class MessageInfo:
    """What framing and decoding need of one message type, precomputed once from the generated class.

    Attributes
    ----------
    msgid, name : int, str
        Message id and name.
    crc_extra : int
        The CRC_EXTRA byte (a hash of the message's base fields) appended to the checksum.
    size : int
        Full payload length with extension fields, bytes; MAVLink 2 senders may truncate trailing zeros.
    unpacker : struct.Struct
        Unpacks a payload padded to ``size`` into the fields in wire order.
    index : dict[str, int]
        Position of each field in the unpacked tuple; an array field's first element (its elements follow it; a
        ``char`` array is one bytes item).
    """

    __slots__ = ("crc_extra", "index", "msgid", "name", "size", "unpacker")

    def __init__(self, cls: Any) -> None:
        self.msgid: int = cls.id
        self.name: str = cls.msgname
        self.crc_extra: int = cls.crc_extra
        self.unpacker: struct.Struct = cls.unpacker
        self.size: int = cls.unpacker.size
        has_arrays = any(cls.array_lengths)
        self.index: dict[str, int] = (
            _flat_index(cls) if has_arrays else {f: i for i, f in enumerate(cls.ordered_fieldnames)}
        )

    def unpack(self, payload: bytes) -> tuple[Any, ...]:
        """The fields of a (possibly truncated) payload, in wire order; ``payload`` must not exceed ``size``."""
        if len(payload) < self.size:
            payload = payload + bytes(self.size - len(payload))
        return self.unpacker.unpack(payload)

    def unpack_from(self, frame: bytes, offset: int, length: int) -> tuple[Any, ...]:
        """The fields of the ``length``-byte payload at ``frame[offset:]`` (no copy when it is not truncated)."""
        if length == self.size:
            return self.unpacker.unpack_from(frame, offset)
        return self.unpack(frame[offset : offset + length])


def _flat_index(cls: Any) -> dict[str, int]:
    """Field positions in the flat tuple ``cls.unpacker`` gives, from its format: one item per scalar, ``N`` per
    numeric array of ``N``, one per ``char`` array (``Ns``), the fields in wire order (``ordered_fieldnames``)."""
    tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<>=!@"))
    if len(tokens) != len(cls.ordered_fieldnames):
        return {}  # a format this reading does not know: the message stays unindexed, as before
    index: dict[str, int] = {}
    at = 0
    for name, (n, code) in zip(cls.ordered_fieldnames, tokens, strict=True):
        index[name] = at
        at += 1 if code == "s" or not n else int(n)
    return index


#: Every message of the dialect by id.
MESSAGES: dict[int, MessageInfo] = {msgid: MessageInfo(cls) for msgid, cls in mavlink.mavlink_map.items()}

#: Message ids by name.
MSG_IDS: dict[str, int] = {info.name: msgid for msgid, info in MESSAGES.items()}


def message_id(name: str) -> int:
    """The id of the message called ``name``; ValueError naming the message when the dialect lacks it."""
    try:
        return MSG_IDS[name]
    except KeyError:
        raise ValueError(f"MAVLink message {name!r} is not in the alphanav dialect") from None


def new_mavlink(file: Any, *, system_id: int, component_id: int) -> Any:
    """A pymavlink ``MAVLink`` object of the project dialect, MAVLink 2, writing packed messages to ``file``.

    ``file`` needs a ``write(bytes)`` method (a pymavlink connection, a socket wrapper, an open file).
    """
    return mavlink.MAVLink(file, srcSystem=system_id, srcComponent=component_id)
