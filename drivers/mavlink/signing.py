"""MAVLink 2 message signing, enforced: only validly signed, fresh messages pass.

A signature block is ``link_id (1) | timestamp (6, little endian, 10 us units since 2015-01-01 UTC) |
signature (6)``, the signature being the first 6 bytes of ``SHA-256(secret_key + frame[:-6])``
(https://mavlink.io/en/guide/message_signing.html). A receiver keeps the highest timestamp it accepted per
logical stream ``(link_id, system id, component id)`` and refuses anything not newer (replays).

Why this module and not pymavlink's own check (``MAVLink.check_signature`` in the generated code of pymavlink
2.4.50): it stores the message's timestamp as the stream's latest *before* it compares the signature. A forged
message with a far-future timestamp and any signature bytes is refused, but the stream's timestamp has already
jumped to the future, so every genuine message after it is refused as a replay: one forged packet locks the
genuine sender out. pymavlink also reports unsigned, badly signed and replayed messages with the same error
("Invalid signature"). Here the timestamp is compared, and the state advanced, only after the signature has
been verified (in constant time), and each refusal has its own reason:

``unsigned``
    No signature block (and the message is not in the configured ``accept_unsigned`` list).
``bad_signature``
    The signature does not match the key (wrong key, forged or corrupted message); no state changes.
``signature_replay``
    A valid signature, but the timestamp is not newer than the stream's latest.
``signature_stale``
    A valid signature on a stream not seen before, with a timestamp more than a minute older than the newest
    timestamp accepted (or, on a live link, than the clock at start-up): a recorded message played back.
``signature_future``
    A valid signature with a timestamp further ahead of the host's wall clock than ``max_future_s`` (off by
    default: only a key holder can produce it, and senders' clocks may be wrong).
"""

from __future__ import annotations

import hashlib
import hmac
import time
from collections.abc import Callable

from alphanav.drivers.mavlink.config import KEY_LEN
from alphanav.drivers.mavlink.framing import Frame

#: The signing epoch, 2015-01-01T00:00:00Z, in UNIX seconds.
SIGNING_EPOCH_UNIX_S = 1420070400
#: Signing timestamps tick in 10 us.
SIGNING_TICKS_PER_S = 100_000
#: A new stream may start up to a minute before the newest accepted timestamp (the MAVLink rule).
NEW_STREAM_TOLERANCE_TICKS = 60 * SIGNING_TICKS_PER_S


def signing_timestamp(unix_s: float) -> int:
    """The signing timestamp (10 us ticks since 2015-01-01 UTC) of a UNIX time in seconds."""
    return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * SIGNING_TICKS_PER_S))


class SignatureVerifier:
    """Checks the signature and freshness of every frame; see the module docstring for the reasons.

    Parameters
    ----------
    key : bytes
        The 32-byte secret key.
    accept_unsigned : iterable of int
        Message ids accepted without a signature.
    initial_timestamp : int
        Signing time (10 us ticks) before any message: the wall clock for live links, so that messages recorded
        in an earlier session are stale; 0 for log replay.
    max_future_ticks : int or None
        Refuse timestamps more than this many ticks ahead of ``wall_clock``; None disables the check.
    wall_clock : callable
        UNIX time in seconds (``time.time``); only used by the future check.
    """

    def __init__(
        self,
        key: bytes,
        *,
        accept_unsigned: frozenset[int] = frozenset(),
        initial_timestamp: int = 0,
        max_future_ticks: int | None = None,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        if len(key) != KEY_LEN:
            raise ValueError(f"a MAVLink signing key has {KEY_LEN} bytes, got {len(key)}")
        self._key = key
        self._accept_unsigned = accept_unsigned
        self._max_future = max_future_ticks
        self._wall_clock = wall_clock
        #: The newest timestamp accepted on any stream (or the initial one).
        self.timestamp = initial_timestamp
        #: The newest accepted timestamp per (link id, system id, component id). Only validly signed messages
        #: create entries, so forged traffic cannot grow it.
        self.streams: dict[tuple[int, int, int], int] = {}
        self.accepted = 0
        self.accepted_unsigned = 0

    def check(self, frame: Frame) -> str | None:
        """None when ``frame`` may pass (the stream's timestamp then advances), else the refusal reason."""
        if not frame.signed:
            if frame.msgid in self._accept_unsigned:
                self.accepted_unsigned += 1
                return None
            return "unsigned"
        raw = frame.raw
        digest = hashlib.sha256(self._key + raw[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, raw[-6:]):
            return "bad_signature"
        timestamp = int.from_bytes(raw[-12:-6], "little")
        stream = (raw[-13], frame.sysid, frame.compid)
        latest = self.streams.get(stream)
        if latest is not None:
            if timestamp <= latest:
                return "signature_replay"
        elif timestamp + NEW_STREAM_TOLERANCE_TICKS < self.timestamp:
            return "signature_stale"
        if self._max_future is not None and timestamp > signing_timestamp(self._wall_clock()) + self._max_future:
            return "signature_future"
        self.streams[stream] = timestamp
        self.timestamp = max(self.timestamp, timestamp)
        self.accepted += 1
        return None

    def status(self) -> dict[str, object]:
        """Streams seen and counts, for health reports."""
        return {
            "accepted": self.accepted,
            "accepted_unsigned": self.accepted_unsigned,
            "streams": {f"{link}/{sysid}/{compid}": ts for (link, sysid, compid), ts in sorted(self.streams.items())},
            "timestamp": self.timestamp,
        }
