"""The kernel's side of a SocketCAN or UDP socket: its receive buffer and what it dropped when that was full.

A raw CAN socket queues received frames in the kernel until the process reads them; when the queue reaches the
socket's receive buffer (``SO_RCVBUF``, by default ``net.core.rmem_default``: 212,992 bytes on Debian, about 470
classic frames as the kernel accounts them) further frames are dropped and counted in the socket's drop counter.
A slow CPU behind a fast bus loses frames there without any frame being seen as bad, so the driver reads the
counter (``SO_MEMINFO``, Linux 3.9 and newer; the same counter ``SO_RXQ_OVFL`` would attach to each frame) and
reports the drops as their own reason. A UDP socket (a MAVLink ``udpin:`` link) has the same buffer and the
same counter (``sk_drops``, which UDP counts when a datagram finds its receive queue full).

``SO_RCVBUF`` requests above ``net.core.rmem_max`` are capped by the kernel; as root (``CAP_NET_ADMIN``)
``SO_RCVBUFFORCE`` passes the cap, which is tried first. The kernel doubles the value asked for (its bookkeeping
overhead) and reports the doubled value; :func:`set_receive_buffer` returns what the kernel reports.
"""

from __future__ import annotations

import socket
import struct
from pathlib import Path

SO_MEMINFO = 55  # <asm-generic/socket.h>; not in Python's socket module
SO_RCVBUFFORCE = 33
SK_MEMINFO_VARS = 9  # the u32 values of SO_MEMINFO (<linux/sock_diag.h>)
SK_MEMINFO_DROPS = 8
RMEM_MAX = Path("/proc/sys/net/core/rmem_max")


def kernel_drops(sock: socket.socket) -> int | None:
    """Frames (datagrams) the kernel dropped for this socket since it was opened; None where not available."""
    try:
        raw = sock.getsockopt(socket.SOL_SOCKET, SO_MEMINFO, 4 * SK_MEMINFO_VARS)
    except OSError:
        return None
    if len(raw) < 4 * (SK_MEMINFO_DROPS + 1):
        return None
    return int(struct.unpack_from("I", raw, 4 * SK_MEMINFO_DROPS)[0])


def receive_buffer(sock: socket.socket) -> int:
    """The socket's receive buffer as the kernel reports it, bytes."""
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


def set_receive_buffer(sock: socket.socket, size_bytes: int) -> int:
    """Ask for a receive buffer of ``size_bytes`` (``SO_RCVBUFFORCE`` when permitted, else ``SO_RCVBUF``, which
    the kernel caps at ``net.core.rmem_max``); returns the size the kernel then reports (about twice the size)."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, size_bytes)
    except OSError:  # not permitted (no CAP_NET_ADMIN): the capped request
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size_bytes)
    return receive_buffer(sock)


def rmem_max() -> int | None:
    """``net.core.rmem_max``, the cap of an unprivileged ``SO_RCVBUF`` request, bytes (None if unreadable)."""
    try:
        return int(RMEM_MAX.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
