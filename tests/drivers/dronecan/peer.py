"""A real DroneCAN node of the ``dronecan`` library (not alphanav's code) as the peer of the tests.

:class:`LibraryNode` runs ``dronecan.make_node`` on a python-can bus (the ``virtual`` interface in unit tests,
``socketcan`` on vcan0 in the VM stage) and broadcasts what a test gives it from its own thread, through the
library's serialization and framing (``Transfer.to_frames``) and its python-can driver's writer thread.
:func:`frames_of` gives the frames the library makes of a message, for tests that feed frames themselves.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

import can
import dronecan

from alphanav.drivers.dronecan import load_types


def types() -> Any:
    """The library's ``dronecan`` module with alphanav's vendor type loaded (``dronecan.TYPENAMES[...]``)."""
    load_types()
    return dronecan


def fix2(**fields: Any) -> Any:
    usec = fields.pop("timestamp_usec", 0)
    msg = types().uavcan.equipment.gnss.Fix2(**fields)
    msg.timestamp.usec = usec
    return msg


def raw_imu(**fields: Any) -> Any:
    usec = fields.pop("timestamp_usec", 0)
    msg = types().uavcan.equipment.ahrs.RawIMU(**fields)
    msg.timestamp.usec = usec
    return msg


def node_status(**fields: Any) -> Any:
    return types().uavcan.protocol.NodeStatus(**fields)


def triad(**fields: Any) -> Any:
    usec = fields.pop("timestamp_usec", 0)
    fields.setdefault("version", 1)
    msg = types().TYPENAMES["alphanav.ins.AngularAccelerationTriad"](**fields)
    msg.timestamp.usec = usec
    return msg


def frames_of(msg: Any, *, node_id: int, transfer_id: int, priority: int = 16) -> list[can.Message]:
    """The CAN frames the library makes of one broadcast of ``msg`` from ``node_id``."""
    transfer = dronecan.transport.Transfer(
        transfer_id=transfer_id % 32, source_node_id=node_id, payload=msg, transfer_priority=priority
    )
    return [
        can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True) for f in transfer.to_frames()
    ]


class LibraryNode:
    """A ``dronecan`` node on ``interface``/``channel`` broadcasting from its own thread; a context manager."""

    def __init__(self, *, interface: str, channel: str, node_id: int) -> None:
        self.node = dronecan.make_node(
            channel, bustype=interface, bitrate=1_000_000, node_id=node_id, node_status_interval=3600.0
        )
        # The library's python-can driver flushes the transmit buffer after each frame; virtual and socketcan
        # buses have none to flush (python-can raises NotImplementedError), which would fail every send.
        self.node._can_driver._bus.flush_tx_buffer = lambda: None
        self._todo: queue.Queue[list[Any] | None] = queue.Queue()
        self.sent = 0
        self.errors: list[BaseException] = []
        self._thread = threading.Thread(target=self._run, name="dronecan-peer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (batch := self._todo.get()) is not None:
            try:
                for msg in batch:
                    self.node.broadcast(msg)
                    self.node.spin(0)  # the library's own housekeeping (transmit feedback)
                    self.sent += 1
            except Exception as exc:  # handed to the test, which fails on it
                self.errors.append(exc)
            finally:
                self._todo.task_done()

    def broadcast(self, messages: list[Any]) -> None:
        """Broadcast ``messages`` in order, from the node's thread; returns once they are queued for sending."""
        self._todo.put(list(messages))
        self._todo.join()
        if self.errors:
            raise self.errors[0]

    def close(self) -> None:
        self._todo.put(None)
        self._thread.join()
        deadline = time.monotonic() + 5.0
        driver = self.node._can_driver
        while not driver._write_queue.empty() and time.monotonic() < deadline:
            time.sleep(0.01)
        self.node.close()

    def __enter__(self) -> LibraryNode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
