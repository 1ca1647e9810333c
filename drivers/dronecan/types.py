"""The DSDL data types this driver reads: the ``dronecan`` library's definitions, plus alphanav's vendor type.

The library parses its shipped DSDL (``uavcan.*``, ``dronecan.*``, ``ardupilot.*``, ...) when it is imported;
:func:`load_types` parses them once more together with alphanav's own namespace (``dsdl/alphanav``: the vendor
message ``alphanav.ins.AngularAccelerationTriad``), which makes the vendor type known to the library too (a
``dronecan`` node in the same process can send it). The library's global type tables are the registry: the data
type ids, signatures (``base_crc``, the multi-frame CRC seed) and the field layouts all come from there; payloads
are decoded by decoders precompiled from those layouts (:mod:`drivers.dronecan.compiled`), checked against the
library's own decoder in the tests.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .compiled import compile_type

#: alphanav's DSDL namespace root (``alphanav.ins.AngularAccelerationTriad``, id 20170).
VENDOR_DSDL = Path(__file__).with_name("dsdl") / "alphanav"

FIX2 = "uavcan.equipment.gnss.Fix2"
RAW_IMU = "uavcan.equipment.ahrs.RawIMU"
NODE_STATUS = "uavcan.protocol.NodeStatus"
ANGULAR_ACCELERATION = "alphanav.ins.AngularAccelerationTriad"

_lock = threading.Lock()
_loaded = False


@dataclass(frozen=True)
class MessageType:
    """One DSDL message type: its name, default data type id, CRC seed, the library's type and its decoders."""

    name: str
    data_type_id: int
    base_crc: int
    dtype: Any  # dronecan.dsdl.CompoundType
    #: The precompiled decoder (:mod:`drivers.dronecan.compiled`), or the library's when the type cannot be compiled.
    decode: Callable[[bytes], Any] = field(compare=False, repr=False)
    #: The same for a transfer sent in CAN FD frames: without tail array optimization (DroneCAN's CAN FD rule).
    decode_fd: Callable[[bytes], Any] = field(compare=False, repr=False, default=lambda p: None)

    def decode_library(self, payload: bytes, tao: bool = True) -> Any:
        """The payload as the library decodes it (a ``dronecan.transport.CompoundValue``), tail array optimized
        unless ``tao`` is False (a CAN FD transfer).

        Raises whatever the library raises for a payload that does not fit the type (the caller counts it).
        """
        import dronecan  # noqa: PLC0415 (the library parses its DSDL on import: ~1 s, only when decoding)

        value = self.dtype()
        value._unpack(dronecan.transport.bits_from_bytes(bytearray(payload)), tao)
        return value


def load_types() -> None:
    """Parse the library's DSDL and alphanav's namespace into the library's tables (once per process)."""
    global _loaded  # noqa: PLW0603 (one parse per process: the library's tables are global themselves)
    with _lock:
        if _loaded:
            return
        import dronecan  # noqa: PLC0415 (see above)

        if ANGULAR_ACCELERATION not in dronecan.TYPENAMES:
            dronecan.load_dsdl(str(VENDOR_DSDL))
        _loaded = True


def message_type(name: str) -> MessageType:
    """The message type ``name`` (full DSDL name).

    Raises
    ------
    ValueError
        No such message type (or a service type, or one without a default data type id).
    """
    load_types()
    import dronecan  # noqa: PLC0415 (see above)

    dtype = dronecan.TYPENAMES.get(name)
    if dtype is None or dtype.kind != dtype.KIND_MESSAGE or not dtype.default_dtid:
        raise ValueError(f"{name!r} is not a DroneCAN message type with a data type id (e.g. {FIX2!r})")
    library = MessageType(name, int(dtype.default_dtid), int(dtype.base_crc), dtype, decode=lambda p: None)
    try:
        decode, decode_fd = compile_type(dtype), compile_type(dtype, tao=False)
    except NotImplementedError:
        decode, decode_fd = library.decode_library, lambda p: library.decode_library(p, tao=False)
    return dataclasses.replace(library, decode=decode, decode_fd=decode_fd)
