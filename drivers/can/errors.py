"""CAN error frames: the controller and bus state they report, for health.

On SocketCAN an error frame's identifier carries error classes and its 8 data bytes the details
(``linux/can/error.h``): data[1] the controller state, data[2] and data[3] the protocol violation and where in the
frame it happened, data[4] the transceiver, data[6] and data[7] the transmit and receive error counters. python-can
passes the class bits on in ``arbitration_id`` (``CAN_ERR_FLAG`` becomes ``is_error_frame``). Other interfaces
use other layouts, so there an error frame is only counted (``generic``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

#: Error classes, bits of the error frame's identifier.
ERROR_CLASSES: dict[int, str] = {
    0x001: "tx_timeout",
    0x002: "lost_arbitration",
    0x004: "controller",
    0x008: "protocol",
    0x010: "transceiver",
    0x020: "no_ack",
    0x040: "bus_off",
    0x080: "bus_error",
    0x100: "restarted",
    0x200: "error_counters",
}
#: Controller problems, bits of data[1].
CONTROLLER: dict[int, str] = {
    0x01: "rx_overflow",
    0x02: "tx_overflow",
    0x04: "rx_warning",
    0x08: "tx_warning",
    0x10: "rx_passive",
    0x20: "tx_passive",
    0x40: "active",
}
#: Protocol violations, bits of data[2].
PROTOCOL: dict[int, str] = {
    0x01: "bit",
    0x02: "form",
    0x04: "stuff",
    0x08: "bit0",
    0x10: "bit1",
    0x20: "overload",
    0x40: "active_error",
    0x80: "tx",
}
_CNT = 0x200
_WARNING_COUNT, _PASSIVE_COUNT = 96, 128  # ISO 11898-1 error counter thresholds


def _bits(value: int, names: dict[int, str]) -> tuple[str, ...]:
    return tuple(name for bit, name in names.items() if value & bit)


@dataclass(frozen=True)
class ErrorFrame:
    """One decoded SocketCAN error frame."""

    classes: tuple[str, ...]
    controller: tuple[str, ...]
    protocol: tuple[str, ...]
    protocol_location: int  # data[3], CAN_ERR_PROT_LOC_* (0 unspecified)
    transceiver: int  # data[4], CAN_ERR_TRX_* (0 unspecified)
    tx_errors: int | None  # data[6] when the frame carries the counters
    rx_errors: int | None
    state: str | None  # the controller state this frame reports, None when it reports none

    def describe(self) -> str:
        """Short human-readable text for the health detail."""
        parts = list(self.classes)
        if self.controller:
            parts.append("controller=" + "+".join(self.controller))
        if self.protocol:
            parts.append("protocol=" + "+".join(self.protocol))
        if self.tx_errors is not None:
            parts.append(f"tec={self.tx_errors} rec={self.rx_errors}")
        return " ".join(parts) or "unspecified"


def decode_socketcan_error(can_id: int, data: bytes | bytearray) -> ErrorFrame:
    """Decode the classes of ``can_id`` and the details in ``data`` (shorter data reads as zeros)."""
    d = bytes(data[:8]).ljust(8, b"\0")
    classes = _bits(can_id, ERROR_CLASSES)
    controller = _bits(d[1], CONTROLLER) if can_id & 0x004 else ()
    tx = rx = None
    if can_id & _CNT:
        tx, rx = d[6], d[7]
    state: str | None = None
    if "bus_off" in classes:
        state = "bus_off"
    elif "rx_passive" in controller or "tx_passive" in controller:
        state = "error_passive"
    elif "rx_warning" in controller or "tx_warning" in controller:
        state = "error_warning"
    elif "active" in controller or "restarted" in classes:
        state = "error_active"
    elif tx is not None and rx is not None:
        worst = max(tx, rx)
        state = "error_passive" if worst >= _PASSIVE_COUNT else "error_warning" if worst >= _WARNING_COUNT else None
    return ErrorFrame(
        classes=classes,
        controller=controller,
        protocol=_bits(d[2], PROTOCOL) if can_id & 0x008 else (),
        protocol_location=d[3] if can_id & 0x008 else 0,
        transceiver=d[4] if can_id & 0x010 else 0,
        tx_errors=tx,
        rx_errors=rx,
        state=state,
    )


@dataclass
class BusErrorState:
    """The bus and controller health that error frames report.

    ``state`` starts as ``error_active`` (nothing reported) and follows what the frames report; ``classes``
    counts error frames by class, ``bus_off_events`` the transitions into bus-off.
    """

    decode: bool  # SocketCAN layout; False: only count
    state: str = "error_active"
    frames: int = 0
    bus_off_events: int = 0
    classes: Counter[str] = field(default_factory=Counter)
    tx_errors: int | None = None
    rx_errors: int | None = None
    last: str = ""
    last_time: float | None = None

    def update(self, can_id: int, data: bytes | bytearray, time: float) -> ErrorFrame | None:
        """Account one error frame received at ``time``; returns the decoded frame (None when generic)."""
        self.frames += 1
        self.last_time = time
        if not self.decode:
            self.classes["unspecified"] += 1
            self.last = "error frame (interface-specific layout, not decoded)"
            return None
        frame = decode_socketcan_error(can_id, data)
        self.classes.update(frame.classes or ("unspecified",))
        if frame.tx_errors is not None:
            self.tx_errors, self.rx_errors = frame.tx_errors, frame.rx_errors
        if frame.state is not None:
            if frame.state == "bus_off" and self.state != "bus_off":
                self.bus_off_events += 1
            self.state = frame.state
        self.last = frame.describe()
        return frame

    def snapshot(self) -> dict[str, object]:
        """Health view: state, counts by class, error counters, the latest frame."""
        return {
            "state": self.state,
            "error_frames": self.frames,
            "bus_off_events": self.bus_off_events,
            "classes": dict(sorted(self.classes.items())),
            "tx_errors": self.tx_errors,
            "rx_errors": self.rx_errors,
            "last": self.last,
            "last_time": self.last_time,
        }
